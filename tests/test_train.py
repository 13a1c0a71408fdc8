"""train.py end to end, as a user runs it: real subprocesses, real Hydra, Lightning, PyBullet, wandb offline."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import REPO

TINY = ["scale=tiny", "final_eval.episodes=1", "final_eval.baseline_episodes=1", "final_eval.workers=1",
        "~callbacks.rollout", "~callbacks.best_checkpoint"]
# The main job keeps its rollout callback (one episode per command) and best-by-success checkpoint.
TINY_ROLLOUTS = [*TINY[:4], "callbacks.rollout.episodes_per_command=1", "callbacks.rollout.workers=1"]


def run_train(args: list[str], cwd: Path, data_root: Path, check: bool = True) -> subprocess.CompletedProcess:
    env = dict(os.environ, TFA_DATA_ROOT=str(data_root), TFA_TORCH_THREADS="1", WANDB_MODE="offline")
    proc = subprocess.run([sys.executable, str(REPO / "train.py"), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)
    if check and proc.returncode != 0:
        raise AssertionError(f"train.py {' '.join(args)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}")
    return proc


@pytest.mark.slow
def test_main_job_trains_teacher_policy_and_evaluates(push_dataset, data_root, tmp_path):
    run_train(["model=tfa", "task=push", *TINY_ROLLOUTS, "channels_last=true"], tmp_path, data_root)
    run = tmp_path / "outputs" / "push-tfa-tiny-seed0"
    summary = json.loads((run / "summary.json").read_text())
    # The teacher was trained once on this dataset and its masks cached beside it.
    assert Path(summary["teacher_ckpt"]).is_file()
    assert Path(summary["teacher_ckpt"]).is_relative_to(push_dataset / "teachers")
    assert any(Path(summary["mask_dir"]).glob("episode_*.npy"))
    assert Path(summary["best_ckpt"]).is_file() and summary["best_ckpt"].split("/")[-1].startswith("best-")
    assert any((run / "rollouts").rglob("*.mp4"))  # the callback's rollout videos
    # the policy trained in channels-last memory (channels_last=true, as asked); the rollouts and the final
    # evaluation below loaded it into default-format modules and eval.py reproduces them
    convs = [v for v in torch.load(summary["best_ckpt"], map_location="cpu", weights_only=False)["state_dict"].values()
             if v.dim() == 4 and min(v.shape[1:]) > 1]
    assert convs and all(v.is_contiguous(memory_format=torch.channels_last) and not v.is_contiguous() for v in convs)
    ev = summary["evaluation"]
    assert {"success", "results"} <= set(ev)
    results = json.loads(Path(ev["results"]).read_text())["protocols"]["benign"]
    assert len(results["episodes"]) == 4  # one per push command
    assert ev["expert_success"] >= 0.75 and ev["random_success"] == 0.0  # ceiling and floor in the same table
    assert "expert" in Path(ev["table"]).read_text()
    assert (run / "csv" / "metrics.csv").is_file()
    assert any((run / "wandb").glob("offline-run-*"))
    # G's reconstruction figures, logged every validation epoch, read back by their command (issue 13)
    proc = subprocess.run([sys.executable, "-m", "tfa_lightning.report.reconstruction", str(run)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (rows,) = json.loads(proc.stdout.splitlines()[-1]).values()
    assert [r["epoch"] for r in rows] == [0] and set(rows[0]) == {"epoch", "val/x_psnr", "val/x_psnr_mean_frame",
                                                                  "val/m_centroid_px", "val/m_centroid_px_mean"}
    assert "| push-tfa-tiny-seed0 | 0 |" in proc.stdout
    # measured afresh from the checkpoint on the same validation windows: the very figures it logged
    proc = subprocess.run([sys.executable, "-m", "tfa_lightning.report.reconstruction", "--ckpt",
                           str(run / "checkpoints" / "last.ckpt"), "--data", str(push_dataset), "--masks",
                           summary["mask_dir"], "--batch-size", "4", "--subsample", "2"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (fresh,) = json.loads(proc.stdout.splitlines()[-1]).values()
    assert fresh == pytest.approx({k: v for k, v in rows[0].items() if k != "epoch"}, rel=1e-4)

    # eval.py on the saved checkpoint reproduces the final evaluation episode by episode (same seeds).
    env = dict(os.environ, TFA_TORCH_THREADS="1")
    proc = subprocess.run([sys.executable, str(REPO / "eval.py"), f"ckpt={summary['best_ckpt']}", "episodes=1",
                           "workers=1", "n_videos=0", "hydra.run.dir=eval_out"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    again = json.loads((tmp_path / "eval_out" / "results.json").read_text())["protocols"]["benign"]
    key = lambda e: (e["command"], e["seed"])  # noqa: E731
    policy_eps = results["episodes"]
    assert sorted(map(key, policy_eps)) == sorted(map(key, again["episodes"]))
    assert {key(e): e["success"] for e in policy_eps} == {key(e): e["success"] for e in again["episodes"]}
    assert {key(e): e["steps"] for e in policy_eps} == {key(e): e["steps"] for e in again["episodes"]}


@pytest.mark.slow
def test_multirun_sweep_shares_one_teacher(push_dataset, data_root, tmp_path):
    # Training seeds share the dataset and the teacher; each checkpoint records its seed for the tables.
    run_train(["-m", "model=vae,tfa", "seed=0,1", *TINY, "final_eval.enabled=false", "hydra.sweep.dir=sweep"],
              tmp_path, data_root)
    summaries = [json.loads(p.read_text()) for p in (tmp_path / "sweep").glob("*/summary.json")]
    assert sorted(s["model"] for s in summaries) == ["tfa", "tfa", "vae", "vae"]
    assert len({s["teacher_ckpt"] for s in summaries if s["model"] == "tfa"}) == 1
    assert len({s["data"] for s in summaries}) == 1
    assert all(Path(s["best_ckpt"]).is_file() for s in summaries)
    seeds = [torch.load(s["best_ckpt"], weights_only=True)["hyper_parameters"]["model"]["training_seed"]
             for s in summaries]
    assert sorted(seeds) == [0, 0, 1, 1]


@pytest.mark.slow
def test_resume_continues_the_step_count(push_dataset, data_root, tmp_path):
    args = ["model=just_encoder", *TINY, "final_eval.enabled=false"]
    run_train([*args, "trainer.max_epochs=1"], tmp_path, data_root)
    ckpt_dir = tmp_path / "outputs" / "push-just_encoder-tiny-seed0" / "checkpoints"
    first = torch.load(ckpt_dir / "last.ckpt", map_location="cpu", weights_only=True)

    again = run_train([*args, "trainer.max_epochs=1"], tmp_path, data_root, check=False)
    assert again.returncode != 0 and "ckpt_path=last" in again.stderr  # a finished run is never overwritten

    run_train([*args, "trainer.max_epochs=2", "ckpt_path=last"], tmp_path, data_root)
    second = torch.load(ckpt_dir / "last.ckpt", map_location="cpu", weights_only=True)
    assert second["epoch"] == first["epoch"] + 1
    assert second["global_step"] == 2 * first["global_step"]


@pytest.mark.slow
def test_bad_input_fails_before_any_work(data_root, tmp_path):
    bad_words = run_train(["task.commands=[push the green box from left to right]", *TINY], tmp_path,
                          tmp_path / "nodata", check=False)
    assert bad_words.returncode != 0 and "green" in bad_words.stderr and "vocabulary" in bad_words.stderr
    missing = run_train(["model=tfa", "model.teacher.ckpt=/no/such/teacher.ckpt", *TINY], tmp_path,
                        data_root, check=False)
    assert missing.returncode != 0 and "/no/such/teacher.ckpt" in missing.stderr
    assert not (tmp_path / "nodata").exists()  # nothing was collected for a run that could not start
    # A sim setting only the world checks: refused before a manifest (or the data folder) exists.
    bad_size = run_train(["sim.image_size=0", *TINY], tmp_path, tmp_path / "nodata", check=False)
    assert bad_size.returncode != 0 and "sim.image_size=0: use an int >= 8" in bad_size.stderr
    assert not (tmp_path / "nodata").exists()
    bad_noise = run_train(["data.expert_noise.std=0.5", *TINY], tmp_path, tmp_path / "nodata", check=False)
    assert bad_noise.returncode != 0 and "data.expert_noise.std=0.5: use 0 (off) to 0.05 m" in bad_noise.stderr
    assert not (tmp_path / "nodata").exists()
    bad_delta = run_train(["data.targets=delta", *TINY], tmp_path, tmp_path / "nodata", check=False)  # tiny: offset 2
    assert bad_delta.returncode != 0 and "set data.target_offset=1" in bad_delta.stderr
    assert not (tmp_path / "nodata").exists()
    assert not list((tmp_path / "outputs").glob("*"))  # and no stub outputs/<name>/ of the runs that failed


@pytest.mark.slow
def test_debug_fast_runs_one_batch_through_everything(push_dataset, data_root, tmp_path):
    run_train(["debug=fast", "model=wo_tfa"], tmp_path, data_root)
    summary = json.loads((tmp_path / "outputs" / "push-wo_tfa-tiny-seed0" / "summary.json").read_text())
    assert summary["epochs"] == 1 and "evaluation" not in summary  # fast_dev_run: no rollouts, no final eval


@pytest.mark.slow
def test_oracle_masks_train_a_policy_with_no_teacher(push_dataset, data_root, tmp_path):
    """model.teacher.oracle=true: the masked branch learns from the target's recorded pixels (a ceiling for the
    teacher, not the method); no teacher is trained or read, and a teacher given beside it is refused."""
    run_train(["debug=fast", "model=tfa", "model.teacher.oracle=true", "name=oracle"], tmp_path, data_root)
    summary = json.loads((tmp_path / "outputs" / "oracle" / "summary.json").read_text())
    assert summary["masks"] == "oracle" and "teacher_ckpt" not in summary and summary["epochs"] == 1
    assert Path(summary["mask_dir"]).parent == data_root / "push_tiny" / "masks"
    both = run_train(["debug=fast", "model=tfa", "model.teacher.oracle=true", "model.teacher.ckpt=t.ckpt",
                      "name=both"], tmp_path, data_root, check=False)
    assert both.returncode != 0 and "model.teacher.oracle=true with model.teacher.ckpt=t.ckpt" in both.stderr


# README's train.py commands (and the experiment rules) as configs: composed, not run.
COMMANDS = [[], ["model=teacher"], ["model=just_encoder"], ["model=vae"], ["model=wo_tfa"], ["model=tfa_blind"],
            ["model=teacher", "model.absent_weight=0", "model.entropy_weight=0", "model.present_weight=0",
             "model.mil_weight=0", "model.warmup_epochs=0", "name=push-teacher-paper-loss"],
            ["ckpt_path=last"], ["debug=fast"], ["trainer=gpu", "scale=paper", "model=wo_tfa"],
            ["scale=paper", "experiment=paper"], ["scale=cpu", "experiment=paper"], ["scale=tiny", "experiment=cpu"],
            ["task=pick", "model.teacher.oracle=true"],
            ["task=pick", "data.gripper_offset=null"]]


@pytest.mark.parametrize("overrides", COMMANDS, ids=lambda o: " ".join(o) or "default")
def test_configs_compose_with_the_method_settings_from_the_experiment(overrides):
    from conftest import compose_train
    from omegaconf import OmegaConf

    cfg = compose_train([*overrides, "data_root=/nowhere"])
    choices = dict(a.split("=") for a in overrides if a.split("=")[0] in ("scale", "experiment"))
    scale = choices.get("scale", "tiny" if "debug=fast" in overrides else "cpu")
    assert cfg.scale.name == scale and cfg.experiment.name == choices.get("experiment", scale)
    model, exp = OmegaConf.to_container(cfg.model, resolve=True), OmegaConf.to_container(cfg.experiment, resolve=True)
    teacher = OmegaConf.to_container(cfg.teacher, resolve=True)
    for t in [teacher] + ([model] if model["name"] == "teacher" else []):
        assert not {"use_generator", "optim", "loss_weights", "res_blocks", "blind"} & set(t)  # no policy keys
    if model["name"] != "teacher":
        policy = exp["policy"]
        assert (model["optim"]["lr"], model["optim"]["scheduler"], model["loss_weights"]["gd"]) == (
            policy["lr"], policy["scheduler"], policy["gd_weight"])
        assert (model["visual_frames"], model["res_blocks"]) == (policy["visual_frames"], policy["res_blocks"])
        assert model["action"] == policy["action"]
        assert model["image_size"] == cfg.scale.image_size and model["blind"] is model["name"].endswith("_blind")
    assert (cfg.data.target_offset, cfg.data.window_stride) == (exp["data"]["target_offset"],
                                                                 exp["data"]["window_stride"])
    assert OmegaConf.to_container(cfg.data.expert_noise, resolve=True) == exp["data"]["expert_noise"]
    # DART demonstrations are the cpu experiment's (session 26); the paper's experiment keeps clean ones
    assert exp["data"]["expert_noise"]["std"] == (0.02 if exp["name"] == "cpu" else 0.0)


def test_no_setting_is_read_through_a_hidden_default():
    """Every value a run uses is stated in a config file: no ${oc.select:...,default} in conf/."""
    assert not [str(p) for p in (REPO / "conf").rglob("*.yaml") if "oc.select" in p.read_text()]


def test_teacher_cache_key_ignores_keys_added_later_at_their_old_value_and_task_all_has_its_own_teacher():
    """A cached teacher stays found when an option is added (at the value that trains what was trained
    before it existed), and is trained anew when the option is used; task=all's teacher settings."""
    from conftest import compose_train

    from tfa_lightning.pipeline import TEACHER_KEYS_ADDED, config_hash, plain, teacher_key

    push = plain(compose_train(["task=push", "data_root=/nowhere"]).teacher)
    assert {k: push[k] for k in TEACHER_KEYS_ADDED} == TEACHER_KEYS_ADDED  # push's defaults are the old teacher
    before = {k: v for k, v in push.items() if k not in TEACHER_KEYS_ADDED}  # a config from before those keys
    assert teacher_key(push, "m1") == config_hash(before, "m1") != teacher_key(push, "m2")
    for key, used in {"scheduler": "cosine", "agree_weight": 1.0, "query": "content", "follow_gate": "unnamed",
                      "follow_floor": 0.1, "mil_background_weight": 1.0,
                      "mil_background_start": 2, "mil_background_stop": 1}.items():
        assert teacher_key({**push, key: used}, "m1") != teacher_key(push, "m1"), key
    for overrides in (["task=all"], ["task=all", "model=teacher"]):
        cfg = compose_train([*overrides, "data_root=/nowhere"])
        t = cfg.model if "model=teacher" in overrides else cfg.teacher
        assert (t.region_context, t.scheduler, t.query, t.frame_subsample) == (4, "cosine", "content", 5)
        assert (t.follow_weight, t.follow_gate) == (1.0, "unnamed")
    assert compose_train(["task=all", "teacher.region_context=2", "data_root=/nowhere"]).teacher.region_context == 2
