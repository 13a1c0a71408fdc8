"""TabletopEnv: the gymnasium contract, info keys, config errors, step limit."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from omegaconf import OmegaConf

import tfa_lightning.sim  # noqa: F401  (registers TFATabletop-v0)
from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.sim.env import TabletopEnv

CONF = Path(__file__).resolve().parents[1] / "conf"
INFO_KEYS = {"success", "lenient_success", "task_done", "at_home", "reached", "wrong_object", "moved", "rival_moved", "phase", "progress", "step", "state", "seg", "disturbances"}


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
def test_env_checker_passes(env):
    check_env(env, skip_render_check=True)


def test_registered_id_makes_the_env_from_the_sim_config():
    cfg = OmegaConf.load(CONF / "sim" / "default.yaml")
    cfg.image_size = 16  # ${scale.image_size} outside a composed config
    e = gym.make("TFATabletop-v0", sim=OmegaConf.to_container(cfg, resolve=True))
    obs, info = e.reset(seed=1, options={"command": "push the blue box from left to right"})
    assert obs.shape == (16, 16, 3) and e.unwrapped.max_steps == cfg.max_steps
    assert e.unwrapped.world.renderer == "tiny"
    e.close()


def test_reset_and_step_info_follow_the_contract(env):
    obs, info = env.reset(seed=5, options={"command": COMMANDS[3]})
    assert INFO_KEYS <= set(info)
    assert obs.dtype == np.uint8 and obs.shape == (32, 32, 3)
    assert info["seg"].dtype == np.uint8 and info["seg"].shape == (32, 32)
    assert info["state"].dtype == np.float32 and info["state"].shape == (8,)
    assert info["step"] == 0 and info["disturbances"] == [] and info["phase"] == "approach"
    action = env.unwrapped.world.home_state
    obs, reward, terminated, truncated, info = env.step(action)
    assert INFO_KEYS <= set(info) and info["step"] == 1
    assert reward == 0.0 and not terminated and not truncated
    assert np.allclose(info["state"], action, atol=0.02)


def test_truncates_at_max_steps():
    e = TabletopEnv(sim={"image_size": 16}, max_steps=3)
    e.reset(seed=0, options={"command": COMMANDS[0]})
    flags = [e.step(e.unwrapped.world.home_state)[3] for _ in range(3)]
    assert flags == [False, False, True]
    e.close()


def test_bad_inputs_are_named(env):
    with pytest.raises(ValueError, match="unknown sim config keys.*colour"):
        TabletopEnv(sim={"image_size": 16, "colour": "red"})
    with pytest.raises(ValueError, match="not one of the paper's commands|outside the vocabulary"):
        env.reset(seed=0, options={"command": "pick up the green bowl"})
    with pytest.raises(TypeError, match="options\\['command'\\]"):
        env.reset(seed=0, options={"command": 3})


def _slide(world, obj, dy):
    pos = world.position(obj.uid)
    world.bc.resetBasePositionAndOrientation(obj.uid, [pos[0], pos[1] + dy, pos[2]], [0, 0, 0, 1])


@pytest.mark.parametrize("knock", [False, True])
def test_success_is_strict_and_ends_the_episode_lenient_success_does_not(env, knock):
    push = next(c for c in COMMANDS if c.task == "push")
    env.reset(seed=3, options={"command": push})
    world = env.unwrapped.world
    home = world.home_state
    _slide(world, world.target, 0.2)  # the named object pushed, the arm at home
    if knock:  # ... and another object knocked 8 cm on the way
        _slide(world, world.distractors[0], 0.08)
    _, reward, terminated, truncated, info = env.step(home)
    assert info["task_done"] and info["at_home"] and info["lenient_success"]
    assert info["success"] == terminated == (reward == 1.0) == (not knock)
    assert info["wrong_object"] == knock and not truncated
    if knock:  # strict success can no longer happen; the lenient one stays latched to the step limit
        _slide(world, world.distractors[0], -0.08)
        _, _, terminated, _, info = env.step(home)
        assert not terminated and not info["success"] and info["lenient_success"] and info["wrong_object"]
