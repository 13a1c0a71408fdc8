"""eval.py as a real subprocess on a tiny trained checkpoint: same seeds, same results; clear errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torch.utils.data import DataLoader

from tfa_lightning.lit.policy import LitPolicy
from tfa_lightning.lit.teacher import LitTeacher
from tfa_lightning.rollout.policies import build_policy, read_policy_checkpoint, rerun_policies
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.expert import ScriptedExpert

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from eval import policy_under_test  # noqa: E402
from tfa_lightning.core.commands import COLOUR_CLASSES, COMMANDS, OBJECT_CLASSES, VOCAB, parse_command

torch.set_num_threads(1)
REPO = Path(__file__).resolve().parents[1]
SIZE, T = 32, 4
ONE = COMMANDS[8].sentence  # push the blue box: keeps each eval.py run to a few episodes
DATA_INFO = {
    "vocab_size": len(VOCAB), "n_objects": len(OBJECT_CLASSES), "n_colours": len(COLOUR_CLASSES),
    "image_size": SIZE, "joint_stats": {"mean": [0.0] * 7 + [0.5], "std": [0.5] * 7 + [0.3]},
}  # fmt: skip


def _model(name: str) -> dict:
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[f"model={name}", "scale=tiny"])
    return OmegaConf.to_container(cfg.model, resolve=True)


def _windows(n: int) -> list[dict[str, torch.Tensor]]:
    g = torch.Generator().manual_seed(0)
    out = []
    for i in range(n):
        c = COMMANDS[6 + i % 4]
        frames = torch.rand(T, 3, SIZE, SIZE, generator=g) * 2 - 1
        out.append({
            "frames": frames, "masks": frames * (frames > 0.5), "bow": torch.from_numpy(c.bag_of_words()),
            "tokens": torch.from_numpy(c.tokens()), "object": torch.tensor(c.object_id),
            "colour": torch.tensor(c.colour_id), "states": torch.zeros(T, 8), "targets": torch.randn(T, 8, generator=g),
        })  # fmt: skip
    return out


@pytest.fixture(scope="module")
def policy_ckpt(tmp_path_factory) -> Path:
    """A tfa LitPolicy at scale=tiny after 2 real training batches, saved by the Trainer."""
    module = LitPolicy(_model("tfa"), DATA_INFO)
    trainer = pl.Trainer(accelerator="cpu", max_epochs=1, limit_train_batches=2, logger=False,
                         enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(module, DataLoader(_windows(4), batch_size=2))
    path = tmp_path_factory.mktemp("ckpt") / "policy.ckpt"
    trainer.save_checkpoint(path)
    return path


def _eval_cmd(tmp: Path, *overrides: str) -> list[str]:
    return [sys.executable, str(REPO / "eval.py"), "scale=tiny", "task=push", f"task.commands=[{ONE}]", "episodes=2",
            "sim.max_steps=12", f"hydra.run.dir={tmp / 'hydra'}", *overrides]


def _eval(tmp: Path, *overrides: str) -> subprocess.CompletedProcess:
    return subprocess.run(_eval_cmd(tmp, *overrides), cwd=tmp, capture_output=True, text=True, timeout=240)


@pytest.mark.slow
def test_same_seeds_same_results_with_one_or_two_workers(policy_ckpt, tmp_path):
    teacher = LitTeacher(_model("teacher"), DATA_INFO, pretrained=False)
    teacher_ckpt = tmp_path / "teacher.ckpt"
    torch.save({"state_dict": teacher.state_dict(), "hyper_parameters": dict(teacher.hparams)}, teacher_ckpt)
    runs = []
    for workers, figure_teacher in ((1, teacher_ckpt), (2, None)):
        out = tmp_path / f"w{workers}"
        proc = _eval(tmp_path, f"ckpt={policy_ckpt}", "disturbance=visual", f"workers={workers}", "n_videos=1",
                     f"out={out}", f"teacher={figure_teacher or 'null'}")
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert "| benign | tfa |" in proc.stdout
        runs.append(json.loads((out / "results.json").read_text()))
        assert (out / "results.md").exists() and (out / "results.csv").exists()
        assert len(list((out / "videos").glob("*.mp4"))) == 2  # n_videos=1 per protocol
        assert len(list(out.glob("gorilla_visual_*.png"))) == 1
        rows = np.load(next(out.glob("gorilla_visual_*.npz")))
        assert ("row_m" in rows) == (figure_teacher is not None)  # the teacher's masked frames, beside m'
        placed = out / "reconstructions_visual.json"  # m' placement and x' PSNR on the policy's own frames
        assert placed.exists() == (figure_teacher is not None)
        if figure_teacher is not None:
            assert rows["row_m"].shape == rows["row_x"].shape and rows["row_m"].dtype == np.uint8
            placed = json.loads(placed.read_text())
            assert len(placed["episodes"]) == 1 and placed["episodes"][0]["frames"] <= 12
            assert set(placed["all_frames"]) == {"m_centroid_px", "m_centroid_px_mean", "x_psnr", "x_psnr_mean_frame",
                                                 "frames"}
            assert placed["all_frames"]["frames"] == placed["episodes"][0]["frames"]
    a, b = runs
    # A script that probes these episodes (docs/results/*/grasp_trace.py) reruns them from the meta alone.
    found, env, policy, expert = rerun_policies(tmp_path / "w1" / "results.json")
    assert found == a
    first = a["protocols"]["benign"]["episodes"][0]
    torch.manual_seed(first["seed"])
    again = run_episode(env, policy, parse_command(first["command"]), first["seed"])
    redo = json.loads(json.dumps(again.record()))
    assert redo == {k: first[k] for k in redo}, (redo, first)
    assert isinstance(expert, ScriptedExpert)
    env.close()
    assert list(a["protocols"]) == ["benign", "visual"]
    assert a["protocols"] == b["protocols"]
    episodes = a["protocols"]["benign"]["episodes"]
    assert [e["command"] for e in episodes] == [ONE, ONE] and all(e["steps"] <= 12 for e in episodes)
    assert episodes[0]["seed"] != episodes[1]["seed"]
    assert a["meta"]["method"] == "tfa" and a["meta"]["start_seed"] == 0
    assert a["meta"]["action"] == "mode"  # the rule the checkpoint was trained with, recorded
    # The same folder again: refused before any work, nothing overwritten.
    before = (tmp_path / "w1" / "results.json").read_text()
    again = _eval(tmp_path, f"ckpt={policy_ckpt}", f"out={tmp_path / 'w1'}")
    assert again.returncode != 0 and "results already exist" in again.stderr
    assert (tmp_path / "w1" / "results.json").read_text() == before


def test_the_action_rule_reaches_the_agent(policy_ckpt):
    """eval.py's action= goes through the policy spec to the agent; null keeps the checkpoint's own."""
    spec = {"kind": "checkpoint", "path": str(policy_ckpt)}
    assert build_policy({**spec, "action": "peak"}, None).action == "peak"
    assert build_policy({**spec, "action": None}, None).action == "mode"


@pytest.mark.slow
def test_teacher_checkpoint_and_missing_file_are_clear_errors(tmp_path):
    teacher = LitTeacher(_model("teacher"), DATA_INFO, pretrained=False)
    path = tmp_path / "teacher.ckpt"
    torch.save({"state_dict": teacher.state_dict(), "hyper_parameters": dict(teacher.hparams)}, path)
    with pytest.raises(ValueError, match="not a policy checkpoint.*'teacher'"):
        read_policy_checkpoint(path)
    proc = _eval(tmp_path, f"ckpt={path}", f"out={tmp_path / 'out'}")
    assert proc.returncode != 0 and "not a policy checkpoint" in proc.stderr
    assert not (tmp_path / "out").exists()  # the error came before any work
    assert not (tmp_path / "hydra").exists()  # and left no stub run folder
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_policy_checkpoint(tmp_path / "missing.ckpt")
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="is not a policy checkpoint: it is a text file") as e:
        read_policy_checkpoint(path)
    assert "weights_only" not in str(e.value)


@pytest.mark.slow
def test_expert_and_random_floor_through_eval(tmp_path):
    proc = _eval(tmp_path, "policy=expert", "sim.max_steps=200", f"out={tmp_path / 'e'}", "n_videos=0", "workers=1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    agg = json.loads((tmp_path / "e" / "results.json").read_text())["protocols"]["benign"]["aggregate"]
    assert agg["overall"]["k"] == agg["overall"]["n"] == 2  # the ceiling: the expert succeeds in both scenes
    proc = _eval(tmp_path, "policy=random", "sim.max_steps=8", f"out={tmp_path / 'r'}", "n_videos=0", "workers=1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads((tmp_path / "r" / "results.json").read_text())
    agg = res["protocols"]["benign"]["aggregate"]
    assert agg["overall"]["k"] == 0 and agg["overall"]["n"] == 2 and sum(agg["failures"].values()) == 2
    with pytest.raises(ValueError, match="policy='oracle'"):
        policy_under_test(OmegaConf.create({"ckpt": None, "policy": "oracle", "random_mode": "uniform"}))
    with pytest.raises(ValueError, match="action='best'.*peak"):  # before the checkpoint is read
        policy_under_test(OmegaConf.create({"ckpt": "missing.ckpt", "policy": None, "action": "best"}))


@pytest.mark.slow
def test_killed_evaluation_runs_only_the_missing_protocols(tmp_path):
    out = tmp_path / "out"
    args = ["policy=random", "disturbance=visual", "n_videos=0", "workers=2", f"out={out}"]
    proc = subprocess.Popen(_eval_cmd(tmp_path, *args), cwd=tmp_path, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 240
    while not (out / "protocols" / "benign.json").exists():
        assert proc.poll() is None, f"eval.py ended before it was killed: {proc.stderr.read().decode()[-3000:]}"
        assert time.time() < deadline, "the benign protocol did not finish within 240 s"
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # during the visual protocol (its two workers are starting)
    proc.wait()
    assert not (out / "results.json").exists()
    benign = out / "protocols" / "benign.json"
    stamp, saved = benign.stat().st_mtime_ns, json.loads(benign.read_text())

    other = _eval(tmp_path, *args[:-1], "start_seed=1", f"out={out}")  # other settings: refused, nothing touched
    assert other.returncode != 0 and "start_seed: 0 (in the folder) vs 1 (asked)" in other.stderr
    again = _eval(tmp_path, *args)  # the same command: only the visual protocol runs
    assert again.returncode == 0, again.stderr[-3000:]
    assert benign.stat().st_mtime_ns == stamp
    res = json.loads((out / "results.json").read_text())
    assert list(res["protocols"]) == ["benign", "visual"] and res["protocols"]["benign"]["episodes"] == saved["episodes"]
    assert len(res["protocols"]["visual"]["episodes"]) == 2
    done = _eval(tmp_path, *args)
    assert done.returncode == 0 and "nothing to run" in done.stdout
