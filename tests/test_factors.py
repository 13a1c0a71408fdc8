"""Held-out scene factors: each changes the frame and leaves the physics (and the expert's success)
alone; values are seeded per factor; no factor renders the nominal scene; bad names are errors."""

from __future__ import annotations

import numpy as np
import pytest

from tfa_lightning.core.commands import commands_for_task
from tfa_lightning.rollout.protocol import run_protocols
from tfa_lightning.sim.camera import NOMINAL_LIGHT
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert
from tfa_lightning.sim.factors import CAMERA_SHIFT, CAMERA_TURN, FACTORS, TABLE_RGBA, SceneFactors, check_factors

PUSH = commands_for_task("push")[0]
PICK = commands_for_task("pick")[1]


def test_unknown_or_repeated_factors_are_named():
    with pytest.raises(ValueError, match=r"factors=\['fog'\]: unknown scene factor\(s\) \['fog'\]; choices: \['light'"):
        check_factors(["fog"], key="factors")
    with pytest.raises(ValueError, match="named twice"):
        check_factors(["light", "light"])
    with pytest.raises(ValueError, match=r"sim.factors=\['glare'\]"):
        TabletopEnv(sim={"image_size": 16, "factors": ["glare"]})
    assert check_factors("camera") == ("camera",) and check_factors(None) == ()


def test_values_are_seeded_per_factor_and_in_range():
    both, alone = SceneFactors(["light", "camera"]).draw(7), SceneFactors(["camera"]).draw(7)
    assert both["camera"] == alone["camera"]  # one stream per factor
    assert SceneFactors(["camera"]).draw(8) != alone
    for seed in range(20):
        v = SceneFactors(FACTORS).draw(seed)
        assert CAMERA_SHIFT[0] - 1e-9 <= np.linalg.norm(v["camera"]["shift"]) <= CAMERA_SHIFT[1] + 1e-9
        assert all(CAMERA_TURN[0] - 1e-9 <= abs(np.degrees(a)) <= CAMERA_TURN[1] + 1e-9 for a in v["camera"]["turn"])
        assert np.linalg.norm(np.subtract(v["table"]["rgba"][:3], TABLE_RGBA[:3])) >= 0.2
        assert v["light"]["direction"][2] > 0.4 and 4 <= v["distractors"]["total"] <= 6


def _frame(factors, command=PUSH, seed=3):
    env = TabletopEnv(sim={"image_size": 32, "factors": factors})
    obs, info = env.reset(seed=seed, options={"command": command})
    return env, obs, info["seg"]


def test_no_factor_is_the_nominal_camera_and_each_factor_changes_the_frame():
    env, nominal, nominal_seg = _frame([])
    cam = env.unwrapped.world.camera
    assert cam.light == NOMINAL_LIGHT and np.allclose(cam.eye, (0.90, 0.0, 0.85))
    env.close()
    for factor in ("light", "table", "camera"):
        env, obs, seg = _frame([factor])
        assert np.abs(obs.astype(int) - nominal).mean() > 3, factor
        assert np.array_equal(seg, nominal_seg) == (factor != "camera"), factor  # the scene itself is the same
        if factor != "table":  # back to the nominal camera and light: exactly the frame without the factor
            env.unwrapped.world.camera.reset_scene()
            assert np.array_equal(env.unwrapped.world.render()[0], nominal), factor
        env.close()


def test_distractors_factor_fills_the_table():
    env = TabletopEnv(sim={"image_size": 16, "factors": ["distractors"]})
    counts = set()
    for seed in range(4):
        for command in (PUSH, PICK):
            env.reset(seed=seed, options={"command": command})
            counts.add(len(env.unwrapped.world.distractors))
    assert counts <= {4, 5, 6} and len(counts) > 1
    env.close()


def _expert(factors, command, seed):
    env = TabletopEnv(sim={"image_size": 32, "factors": factors})
    expert = ScriptedExpert(env)
    obs, info = env.reset(seed=seed, options={"command": command})
    expert.reset(command)
    frames, states = [obs], [info["state"]]
    while True:
        obs, _, terminated, truncated, info = env.step(expert.act(obs))
        frames.append(obs)
        states.append(info["state"])
        if terminated or truncated:
            break
    env.close()
    return np.stack(frames), np.stack(states), info


@pytest.mark.slow
@pytest.mark.parametrize("command", [PUSH, PICK], ids=["push", "pick"])
def test_view_factors_leave_the_physics_and_the_experts_success_alone(command):
    frames, states, info = _expert([], command, 4)
    assert info["success"]
    for factor in ("light", "table", "camera"):
        f, s, i = _expert([factor], command, 4)
        assert np.array_equal(s, states) and i["success"], factor
        assert not np.array_equal(f, frames), factor


@pytest.mark.slow
def test_factor_protocols_are_rows_of_their_own(tmp_path):
    payload = run_protocols({"kind": "expert"}, {"method": "expert"}, [PUSH], {"image_size": 32},
                            {"benign": None, "light": None, "distractors": None}, tmp_path / "eval", episodes=1,
                            factors={"light": ["light"], "distractors": ["distractors"]}, progress=False)
    assert payload["meta"]["factors"] == {"light": ["light"], "distractors": ["distractors"]}
    assert payload["meta"]["sim"] == {"image_size": 32}  # the benign protocol's scenes are nominal
    for name in ("benign", "light", "distractors"):
        block = payload["protocols"][name]
        assert not block["aggregate"]["disturbed"] and block["aggregate"]["counted"] == 1
    assert payload["protocols"]["light"]["episodes"][0]["seed"] == payload["protocols"]["benign"]["episodes"][0]["seed"]
    assert payload["protocols"]["light"]["episodes"][0]["success"]
    with pytest.raises(ValueError, match=r"factors name protocols \['camera'\] that are not run"):
        run_protocols({"kind": "expert"}, {"method": "expert"}, [PUSH], {"image_size": 32}, {"benign": None},
                      tmp_path / "other", episodes=1, factors={"camera": ["camera"]})
