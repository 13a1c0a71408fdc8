"""DAgger: the expert's labels from the arm's own pose (sim.dagger), dagger.py's episodes and train.py's
aggregation of them (data.dagger), with real PyBullet, Lightning and Hydra."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import pytest
import torch
from conftest import REPO, compose_train
from omegaconf import OmegaConf

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.core.seeds import train_seed
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.dagger import PathLabeller
from tfa_lightning.sim.expert import ScriptedExpert

PUSH = commands_for_task("push")


class _Labels:
    """The labels executed as a policy; with ``lost``, the arm is first taken straight down to the push
    start in 10 steps (a shorter path than the expert's) and held there for 20 (the stall of session 27)."""

    needs_state = True

    def __init__(self, env, lost: bool = False) -> None:
        self.env, self.lost = env, lost
        self.labeller = PathLabeller(env)

    def reset(self, command) -> None:
        self.labeller.reset(command)
        self.t = 0

    def act(self, frame, state):
        self.t += 1
        label = self.labeller.label(state)
        if self.lost and self.t <= 30:
            world = self.env.unwrapped.world
            start = self.labeller.expert.plan()[1].end  # the push start, low behind the target
            pos = world.home_ee + (start - world.home_ee) * min(1.0, self.t / 10)
            return np.append(self.labeller.expert.joints_for(pos, 0.0), 0.0).astype(np.float32)
        return label


@pytest.mark.parametrize("lost", [False, True], ids=["from_home", "from_a_stall"])
def test_the_labels_executed_finish_every_push(env, lost):
    # From home, and from the pose a stalled policy stands in: what the labels say is the whole task
    # (the target pushed, nothing else moved, the arm home). A label that only agreed with the expert
    # along its own path would leave the lost arm where it is.
    for c in PUSH:
        result = run_episode(env, _Labels(env, lost=lost), c, train_seed(0, COMMANDS.index(c), 0))
        assert result.success, (c.sentence, result.failure, result.record())
        assert result.info["still_steps"] < 25  # it left the stall (held for 20 steps by the test itself)


def test_the_labels_agree_with_the_expert_on_its_own_states(env):
    # On the expert's own clean path the label is (about) the expert's own target: DAgger's labels
    # and the demonstrations' say the same where both exist.
    errors = []
    for c in PUSH:
        obs, info = env.reset(seed=train_seed(0, COMMANDS.index(c), 1), options={"command": c})
        expert, labeller = ScriptedExpert(env), PathLabeller(env)
        expert.reset(c)
        labeller.reset(c)
        while True:
            label = labeller.label(info["state"])
            action = expert.act(obs)
            errors.append(np.abs(label[:7] - action[:7]).max())
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        assert info["success"], c.sentence
    assert np.median(errors) < 0.04, np.median(errors)  # rad; the expert's target leads the arm by up to 0.15


def test_the_labeller_refuses_pick_and_a_bad_lookahead(env):
    pick = commands_for_task("pick")[0]
    with pytest.raises(ValueError, match="push"):
        PathLabeller(env).reset(pick)
    with pytest.raises(ValueError, match="lookahead=0"):
        PathLabeller(env, lookahead=0)


# ---------------------------------------------------------------- dagger.py and train.py's data.dagger


@pytest.fixture(scope="module")
def tiny_policy(push_dataset, tmp_path_factory) -> Path:
    """A tfa policy at scale=tiny after 2 real batches of push_dataset's windows, saved by the Trainer."""
    from tfa_lightning.lit.datamodule import EpisodeDataModule
    from tfa_lightning.lit.policy import LitPolicy

    cfg = compose_train(["model=wo_tfa", "scale=tiny"])
    dm = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, subsample=1)
    dm.setup()
    module = LitPolicy(OmegaConf.to_container(cfg.model, resolve=True), dm.data_info)
    trainer = pl.Trainer(accelerator="cpu", max_epochs=1, limit_train_batches=2, limit_val_batches=0, logger=False,
                         enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(module, dm.train_dataloader())
    path = tmp_path_factory.mktemp("policy") / "policy.ckpt"
    trainer.save_checkpoint(path)
    return path


def _run(script: str, args: list[str], cwd: Path, data_root: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, TFA_DATA_ROOT=str(data_root), TFA_TORCH_THREADS="1", WANDB_MODE="offline")
    return subprocess.run([sys.executable, str(REPO / script), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=900)


@pytest.fixture(scope="module")
def dagger_dir(tiny_policy, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dagger") / "push_tiny_dagger"
    proc = _run("dagger.py", [f"ckpt={tiny_policy}", f"out={out}", "scale=tiny", "episodes_per_command=1",
                              "workers=1", "progress=false"], out.parent, out.parent)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out


def test_dagger_py_records_the_policys_states_and_the_experts_labels(dagger_dir, tiny_policy, env):
    manifest = json.loads((dagger_dir / "manifest.json").read_text())
    assert manifest["complete"] and manifest["settings"]["seed"] == 1  # not the demonstrations' scenes (0)
    assert manifest["settings"]["dagger"]["ckpt"] == str(tiny_policy.resolve())
    names = manifest["split"]["train"] + manifest["split"]["val"]
    assert len(names) == len(PUSH)
    from tfa_lightning.data.episode import read_episode

    for name in names:
        e = read_episode(dagger_dir / name)
        assert e.meta["dagger"]["lookahead"] == 1.5 and "success" in e.meta
        # Replayed: the same policy on the same scene visits the same states, and each recorded action is the
        # label of the state it was recorded at, not the policy's own action.
        from tfa_lightning.rollout.dagger import DaggerPolicy
        from tfa_lightning.rollout.policies import build_policy

        replay = DaggerPolicy(build_policy({"kind": "checkpoint", "path": str(tiny_policy)}, env), PathLabeller(env))
        torch.manual_seed(e.meta["seed"])
        again = run_episode(env, replay, e.command, e.meta["seed"], record=True)
        np.testing.assert_allclose(again.states, e.states, atol=1e-5)
        np.testing.assert_allclose(again.actions, e.actions, atol=1e-5)
    # a rerun of the same command finds the folder whole: nothing is run or written again
    before = {p: p.stat().st_mtime_ns for p in dagger_dir.rglob("meta.json")}
    proc = _run("dagger.py", [f"ckpt={tiny_policy}", f"out={dagger_dir}", "scale=tiny", "episodes_per_command=1",
                              "workers=1"], dagger_dir.parent, dagger_dir.parent)
    assert proc.returncode == 0 and "0 run, 4 reused" in proc.stdout, proc.stderr[-3000:]
    assert before == {p: p.stat().st_mtime_ns for p in dagger_dir.rglob("meta.json")}


def test_the_dagger_episodes_join_the_train_split_only(push_dataset, dagger_dir):
    from tfa_lightning.lit.datamodule import EpisodeDataModule

    plain = EpisodeDataModule(push_dataset, mode="windows", window=4, subsample=1)
    plain.setup()
    both = EpisodeDataModule(push_dataset, mode="windows", window=4, subsample=1, dagger=[str(dagger_dir)])
    both.setup()
    assert len(both.train_set.store.episodes) == len(plain.train_set.store.episodes) + len(PUSH)
    assert len(both.val_set) == len(plain.val_set)  # validation stays the demonstrations'
    assert both.data_info["dagger"][0]["root"] == str(dagger_dir) and "dagger" not in plain.data_info
    frames = EpisodeDataModule(push_dataset, mode="frames", dagger=[str(dagger_dir)])  # the teacher: demos only
    frames.setup()
    assert "dagger" not in frames.data_info


@pytest.mark.slow
def test_train_py_trains_on_demonstrations_and_dagger_episodes(push_dataset, data_root, dagger_dir, tmp_path):
    from test_train import TINY, run_train

    run_train(["model=tfa", *TINY, "final_eval.enabled=false", f"data.dagger=[{dagger_dir}]"], tmp_path, data_root)
    summary = json.loads((tmp_path / "outputs" / "push-tfa-tiny-seed0" / "summary.json").read_text())
    assert summary["dagger"] == [str(dagger_dir)]
    key = Path(summary["mask_dir"]).name  # the same teacher's masks, built in the DAgger folder too
    assert len(list((dagger_dir / "masks" / key).glob("episode_*.npy"))) == len(PUSH)
    hp = torch.load(summary["best_ckpt"], map_location="cpu", weights_only=True)["hyper_parameters"]
    assert hp["data_info"]["dagger"][0]["episodes"] == len(PUSH)


def test_bad_dagger_input_is_refused_with_what_to_do(push_dataset, dagger_dir, tiny_policy, tmp_path):
    from tfa_lightning.data.manifest import ManifestError
    from tfa_lightning.lit.datamodule import EpisodeDataModule
    from tfa_lightning.rollout.dagger import collect_dagger

    demos = EpisodeDataModule(push_dataset, mode="windows", window=4, subsample=1, dagger=[str(push_dataset)])
    with pytest.raises(ManifestError, match="not of DAgger episodes"):
        demos.setup()
    missing = EpisodeDataModule(push_dataset, mode="windows", window=4, subsample=1, dagger=[str(tmp_path / "none")])
    with pytest.raises(FileNotFoundError, match="python dagger.py ckpt="):
        missing.setup()
    sim = OmegaConf.to_container(compose_train(["scale=tiny"]).sim, resolve=True)
    own = tmp_path / "own_scenes"
    collect_dagger(tiny_policy, own, "push", 1, seed=0, workers=1, sim=sim, progress=False)
    same_seed = EpisodeDataModule(push_dataset, mode="windows", window=4, subsample=1, dagger=[str(own)])
    with pytest.raises(ManifestError, match="the demonstrations' own scenes"):
        same_seed.setup()
    with pytest.raises(ValueError, match="task='pick'"):
        collect_dagger(tiny_policy, tmp_path / "pick", "pick", 1, seed=1, workers=1, sim=sim, progress=False)
    with pytest.raises(ValueError, match="sim.image_size=64"):
        collect_dagger(tiny_policy, tmp_path / "big", "push", 1, seed=1, workers=1, sim={**sim, "image_size": 64},
                       progress=False)
    with pytest.raises(FileExistsError, match="other settings"):  # never mixed with another policy's episodes
        collect_dagger(tiny_policy, dagger_dir, "push", 1, seed=1, workers=1, sim=sim, lookahead=3.0, progress=False)
    assert not (tmp_path / "pick").exists() and not (tmp_path / "big").exists()
