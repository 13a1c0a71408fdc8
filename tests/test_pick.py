"""Pick in closed loop (issue 11): a policy trained on a few real pick demonstrations, run in PyBullet."""

from __future__ import annotations

import json

import lightning.pytorch as pl
import pytest
import torch
from conftest import compose_train
from omegaconf import OmegaConf

from tfa_lightning.core.commands import parse_command
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.policy import LitPolicy
from tfa_lightning.rollout.agent import PolicyAgent
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv

torch.set_num_threads(1)
WINDOW = 8


def _replay_demo_scenes(module: LitPolicy, root, names: list[str], sim: dict) -> list[dict]:
    """The policy in closed loop in the scenes (seed and command) of the demonstrations ``names``: did the hand
    reach the target, was the target lifted (the grasp held), and how far the gripper ever closed."""
    env, agent, out = TabletopEnv(sim=sim, max_steps=120), PolicyAgent(module), []
    for name in names:
        meta = json.loads((root / name / "meta.json").read_text())
        r = run_episode(env, agent, parse_command(meta["command"]), int(meta["seed"]), record=True)
        out.append({"episode": name, "reached": r.info["ever_reached"], "lifted": r.info["ever_task_done"],
                    "closed_to": float(r.states[:, 7].min()), "failure": r.failure})
    env.close()
    return out


@pytest.mark.slow
def test_a_policy_trained_on_pick_demonstrations_reaches_grasps_and_lifts_in_closed_loop(pick_dataset):
    """Behaviour cloning on one demonstration of each pick command (the train split, 32 x 32, vision only: E
    and the LSTM-MDN motor, scale=tiny's just_encoder with a wider z and LSTM), then the policy drives the arm
    in those demonstrations' scenes. Trained, it reaches the target in most of them and lifts it in some,
    so it closed on it with a grasp that held; the same network untrained lifts nothing and never closes.
    Windows, targets, the agent's context, action scaling and the gripper all have to agree for this."""
    cfg = compose_train(["task=pick", "scale=tiny"])
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    dm = EpisodeDataModule(pick_dataset, mode="windows", batch_size=8, window=WINDOW, subsample=1, target_offset=2,
                           window_stride=2)
    dm.setup("fit")
    names = json.loads((pick_dataset / "manifest.json").read_text())["split"]["train"]
    assert len(names) == 6  # one demonstration of each pick command

    model = OmegaConf.to_container(compose_train(["model=just_encoder", "task=pick", "scale=tiny"]).model, resolve=True)
    model.update(z_dim=16, lstm_hidden=64, z_dropout=0.0, agent_context=WINDOW)
    model["optim"]["lr"] = 1e-3
    torch.manual_seed(0)
    module = LitPolicy(model, dm.data_info)
    untrained = _replay_demo_scenes(module, pick_dataset, names, sim)
    module.train()  # the agent put it in eval mode
    pl.Trainer(accelerator="cpu", max_epochs=60, logger=False, enable_checkpointing=False, enable_progress_bar=False,
               enable_model_summary=False, limit_val_batches=0).fit(module, dm.train_dataloader())
    trained = _replay_demo_scenes(module, pick_dataset, names, sim)

    assert sum(e["reached"] for e in trained) >= 4, trained
    assert sum(e["lifted"] for e in trained) >= 2, trained
    assert not any(e["lifted"] for e in untrained) and min(e["closed_to"] for e in untrained) > 0.5, untrained
