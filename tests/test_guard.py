"""The table floor under a trained policy's targets (sim/guard.py, eval.py ee_floor=): it raises a target whose
grasp point is below the floor and nothing else, never touches the scripted expert's targets at the default
evaluation floor, reaches the agent through eval.py's spec, and refuses bad values."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import compose_train
from omegaconf import OmegaConf

from tfa_lightning.core.commands import COMMANDS, VOCAB
from tfa_lightning.lit.policy import LitPolicy
from tfa_lightning.rollout.agent import PolicyAgent
from tfa_lightning.rollout.policies import build_policy, check_spec, expert_policy
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.guard import TableFloor, check_floor
from tfa_lightning.sim.robot import DOWN, HOME_JOINTS

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from eval import policy_under_test  # noqa: E402

FLOOR = 0.01  # the value session 33 evaluated: under every expert target (push 1.7 cm, pick grasp >= 1.1 cm)


@pytest.fixture(scope="module")
def floor():
    f = TableFloor(FLOOR)
    yield f
    f.close()


def test_a_target_below_the_floor_is_raised_to_it_and_nothing_else_moves(floor):
    floor.grasp_point(HOME_JOINTS)
    for target in ([0.5, 0.0, 0.002], [0.45, 0.15, -0.01], [0.6, -0.2, 0.006]):
        q = floor.solve(np.array(target), DOWN)
        low, _ = floor.grasp_point(q)
        assert low[2] < FLOOR - 0.002  # the IK put it under the floor (below the table is where it can be asked)
        action = np.append(q, 0.3).astype(np.float32)
        raised = floor(action)
        pos, orn = floor.grasp_point(raised[:7].astype(np.float64))
        assert FLOOR - 0.002 < pos[2] < FLOOR + 0.005, pos
        assert np.linalg.norm(pos[:2] - low[:2]) < 0.003  # the same point across the table
        assert abs(np.dot(orn, DOWN)) > 0.999  # the hand still points down
        assert raised[7] == action[7]  # the gripper command is left alone
    home = np.append(HOME_JOINTS, 1.0).astype(np.float32)
    before = floor.raised
    assert np.array_equal(floor(home), home) and floor.raised == before  # above the floor: the very same target


def test_the_floor_never_changes_the_scripted_experts_targets(floor):
    """At FLOOR every target the expert sends, pushes and picks (one scene per command), is left as it is: the
    floor cannot teach or forbid anything the demonstrations show."""
    cfg = compose_train(["task=all"])
    env = TabletopEnv(sim=OmegaConf.to_container(cfg.sim, resolve=True))
    before = floor.raised
    try:
        for i, command in enumerate(COMMANDS):
            result = run_episode(env, expert_policy(env), command, seed=3 * i + 2, record=True)
            assert result.success, command.sentence
            for a in result.actions:
                assert np.array_equal(floor(a), a), (command.sentence, a)
    finally:
        env.close()
    assert floor.raised == before


def test_the_floor_reaches_the_agent_through_the_spec(tmp_path, floor):
    """A trained policy's spec with ee_floor gives an agent whose actions are the floor applied to the bare agent's.
    The untrained network's targets sit near its joint statistics' mean: a pose with the grasp point on the table."""
    floor.grasp_point(HOME_JOINTS)
    low = floor.solve(np.array([0.5, 0.0, 0.0]), DOWN)
    model = OmegaConf.to_container(compose_train(["model=tfa", "scale=tiny"]).model, resolve=True)
    info = {"vocab_size": len(VOCAB), "n_objects": 8, "n_colours": 5, "image_size": 32,
            "joint_stats": {"mean": low.tolist() + [0.5], "std": [0.001] * 7 + [0.3]}}
    torch.manual_seed(0)
    module = LitPolicy(model, info)
    path = tmp_path / "policy.ckpt"
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams),
                "pytorch-lightning_version": "2"}, path)
    spec = {"kind": "checkpoint", "path": str(path), "action": None}
    bare, floored = build_policy(spec, None), build_policy({**spec, "ee_floor": FLOOR}, None)
    assert bare.floor is None and isinstance(floored.floor, TableFloor)
    frame = np.random.default_rng(0).integers(0, 255, (32, 32, 3), dtype=np.uint8)
    for agent in (bare, floored):
        agent.reset(COMMANDS[8])
    raw, out = bare.act(frame), floored.act(frame)
    assert np.array_equal(out, floored.floor(raw)) and not np.allclose(out, raw)
    assert isinstance(bare, PolicyAgent)


@pytest.mark.parametrize("value,message", [(-0.01, "use 0 to 0.1 m"), (0.5, "use 0 to 0.1 m"),
                                           ("high", "metres"), (float("nan"), "use 0 to 0.1 m")])
def test_a_bad_floor_is_refused_naming_the_key(value, message):
    with pytest.raises(ValueError, match=f"ee_floor=.*{message}"):
        check_floor(value)
    with pytest.raises(ValueError, match=f"ee_floor=.*{message}"):
        policy_under_test(OmegaConf.create({"ckpt": "missing.ckpt", "policy": None, "action": None,
                                            "ee_floor": value}))


def test_a_floor_for_the_expert_or_random_is_refused():
    with pytest.raises(ValueError, match="ee_floor=0.01 applies to a trained policy"):
        policy_under_test(OmegaConf.create({"ckpt": None, "policy": "expert", "random_mode": "uniform",
                                            "ee_floor": 0.01}))
    with pytest.raises(ValueError, match="applies to a trained policy.*policy=random"):
        check_spec({"kind": "random", "ee_floor": 0.01})
