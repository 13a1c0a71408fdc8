"""Disturbances: each fires when its trigger holds and changes the scene as described;
visual ones never touch the physics; configs compose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.sim.disturbances import Disturbances
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert

CONF = Path(__file__).resolve().parents[1] / "conf"
PICK = commands_for_task("pick")[0]
PUSH = commands_for_task("push")[2]


def _run(kinds, command, seed, **params):
    """An expert episode with the given disturbances: per step target position, state, seg, events."""
    env = TabletopEnv(sim={"image_size": 32}, disturbance={"kinds": kinds, "fire_probability": 1.0, **params})
    expert = ScriptedExpert(env)
    obs, info = env.reset(seed=seed, options={"command": command})
    expert.reset(command)
    w = env.unwrapped.world
    log = {"target": [w.position(w.target.uid)], "state": [info["state"]], "seg": [info["seg"]],
           "held": [False], "frames": [obs]}
    for _ in range(90):
        obs, _, terminated, truncated, info = env.step(expert.act(obs))
        log["target"].append(w.position(w.target.uid))
        log["state"].append(info["state"])
        log["seg"].append(info["seg"])
        log["held"].append(w.held(w.target.uid))
        log["frames"].append(obs)
        if terminated or truncated:
            break
    log["events"], log["info"], log["lift"] = info["disturbances"], info, w.lift_height()
    env.close()
    return {k: np.array(v) if k in ("target", "state", "seg", "frames") else v for k, v in log.items()}


@pytest.mark.slow
def test_shift_moves_the_target_5_to_15_cm_as_the_gripper_closes():
    log = _run(["shift"], PICK, 3)
    assert [e["kind"] for e in log["events"]] == ["shift"]
    k = log["events"][0]["step"]
    moved = np.linalg.norm(log["target"][k, :2] - log["target"][k - 1, :2])
    assert 0.05 - 1e-3 <= moved <= 0.15 + 1e-3
    assert not any(log["held"][: k + 1])  # it fired before the grasp
    assert not log["info"]["success"]  # the expert does not replan: the disturbance mattered


@pytest.mark.slow
def test_take_removes_the_target_from_the_gripper():
    log = _run(["take"], PICK, 4)
    assert [e["kind"] for e in log["events"]] == ["take"]
    k = log["events"][0]["step"]
    assert log["held"][k - 1] and not any(log["held"][k:])
    assert log["lift"] < 0.01  # back on the table
    assert np.linalg.norm(log["target"][-1, :2] - np.array(log["events"][0]["to"])) < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["hands", "gorilla"])
def test_visual_ghosts_are_seen_but_never_touch_the_physics(kind):
    clean = _run([], PUSH, 5)
    seen = _run([kind], PUSH, 5, cover_probability=1.0)
    assert [e["kind"] for e in seen["events"]] == [kind]
    k = seen["events"][0]["step"]
    assert max((s == 255).sum() for s in seen["seg"][k : k + 10]) > 20 and (clean["seg"] != 255).all()
    assert not np.array_equal(seen["frames"], clean["frames"])
    assert np.array_equal(seen["state"], clean["state"]) and np.array_equal(seen["target"], clean["target"])
    assert seen["info"]["success"]


@pytest.mark.slow
def test_fires_are_capped_and_physical_kinds_skip_push():
    log = _run(["hands"], PUSH, 6, duration=[2, 2], max_fires=2)
    assert 1 <= len(log["events"]) <= 2
    env = TabletopEnv(sim={"image_size": 16}, disturbance={"kinds": ["shift", "take"]})
    env.reset(seed=0, options={"command": PUSH})
    assert env.disturbances.active == ()
    env.close()


@pytest.mark.parametrize("name", ["none", "physical", "visual", "all", "hands", "gorilla"])
def test_configs_compose_into_disturbances(name):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(overrides=[f"+disturbance={name}"])
    d = Disturbances(**OmegaConf.to_container(cfg.disturbance, resolve=True))
    assert (d.kinds == ()) == (name == "none")


def test_unknown_kind_is_named():
    with pytest.raises(ValueError, match="unknown kinds \\['wind'\\]"):
        Disturbances(kinds=["wind"])


@pytest.mark.slow
def test_one_kind_per_episode_is_seeded():
    env = TabletopEnv(sim={"image_size": 16}, disturbance={"kinds": ["shift", "take", "hands", "gorilla"]})
    picks = []
    for seed in range(12):
        env.reset(seed=seed, options={"command": COMMANDS[0]})
        picks.append(env.disturbances.active)
    env.reset(seed=3, options={"command": COMMANDS[0]})
    assert env.disturbances.active == picks[3]
    assert all(len(a) == 1 for a in picks) and len(set(picks)) > 1
    env.close()
