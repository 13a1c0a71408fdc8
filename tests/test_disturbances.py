"""Disturbances: each strikes when its trigger says and changes the scene as described; visual ones
never touch the physics; the step trigger does not depend on the policy; going_well reads the world;
configs compose; bad configs are named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.rollout.policies import RandomPolicy
from tfa_lightning.sim.disturbances import KINDS, Disturbances, going_well
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert
from tfa_lightning.sim.world import WRONG_MOVE

CONF = Path(__file__).resolve().parents[1] / "conf"
PICK = commands_for_task("pick")[0]
PUSH = commands_for_task("push")[2]


def _run(kinds, command, seed, policy="expert", limit=90, **params):
    """One episode with the given disturbances: per step target position, state, seg, frames, events."""
    env = TabletopEnv(sim={"image_size": 32}, disturbance={"kinds": kinds, **params})
    if policy == "expert":
        agent = ScriptedExpert(env)
    else:
        agent = RandomPolicy(env.action_space.low, env.action_space.high, lambda: env.unwrapped.world.home_state,
                             seed=seed)
    obs, info = env.reset(seed=seed, options={"command": command})
    agent.reset(command)
    w = env.unwrapped.world
    log = {"target": [w.position(w.target.uid)], "state": [info["state"]], "seg": [info["seg"]],
           "held": [False], "frames": [obs]}
    for _ in range(limit):
        obs, _, terminated, truncated, info = env.step(agent.act(obs))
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
    log = _run(["shift"], PICK, 3, trigger="state")
    assert [e["kind"] for e in log["events"]] == ["shift"]
    k = log["events"][0]["step"]
    moved = np.linalg.norm(log["target"][k, :2] - log["target"][k - 1, :2])
    assert 0.05 - 1e-3 <= moved <= 0.15 + 1e-3
    assert not any(log["held"][: k + 1])  # it fired before the grasp
    assert log["events"][0]["going_well"]  # the state trigger strikes only episodes going well
    assert not log["info"]["success"]  # the expert does not replan: the disturbance mattered


@pytest.mark.slow
def test_take_removes_the_target_from_the_gripper():
    log = _run(["take"], PICK, 4, trigger="state")
    assert [e["kind"] for e in log["events"]] == ["take"]
    k = log["events"][0]["step"]
    assert log["held"][k - 1] and not any(log["held"][k:])
    assert log["lift"] < 0.01  # back on the table
    assert np.linalg.norm(log["target"][-1, :2] - np.array(log["events"][0]["to"])) < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 5])  # a back_aside slide, and one that finds only the fallback spot
def test_slide_takes_a_pushed_target_off_the_pushers_path_mid_push(seed):
    clean = _run([], PUSH, seed)
    log = _run(["slide"], PUSH, seed, trigger="state")
    [event] = log["events"]
    k = event["step"]
    assert event["kind"] == "slide" and event["going_well"]
    assert event["direction"] == ("back_aside" if seed == 3 else "elsewhere")
    # Row k: after step k, where the slide put it (log) and where it would have been (clean).
    assert np.array_equal(log["state"][: k + 1], clean["state"][: k + 1])  # nothing changed before it struck
    progress = clean["target"][k, 1] - clean["target"][0, 1]  # the camera's right is world +y
    assert 0.02 <= progress <= 0.10  # mid-push
    moved = log["target"][k, :2] - clean["target"][k, :2]
    radius = 0.043  # the blue box
    assert moved[1] <= 0.02 and np.linalg.norm(moved) >= radius + 0.045  # off the path, never pushed on for it
    if event["direction"] == "back_aside":
        assert abs(moved[0]) >= radius + 0.045 and -0.08 - 1e-6 <= moved[1] <= -0.03 + 1e-6
    assert clean["info"]["success"] and not log["info"]["success"]  # the expert does not replan


@pytest.mark.slow
def test_a_physical_strike_with_no_clear_spot_waits_for_one():
    """A crowded strip can leave no spot off the path: nothing changes, and it strikes at the next step."""
    def first_strike(crowded_until: int):
        env = TabletopEnv(sim={"image_size": 16}, disturbance={"kinds": ["slide"], "steps": [10, 10]})
        find = env.disturbances._free_spot
        env.disturbances._free_spot = lambda world, propose: None if world.steps <= crowded_until else find(world, propose)
        expert = ScriptedExpert(env)
        obs, info = env.reset(seed=2, options={"command": PUSH})
        expert.reset(PUSH)
        while not info["disturbances"] and info["step"] < 40:
            obs, _, _, _, info = env.step(expert.act(obs))
        env.close()
        return info["disturbances"][0]["step"]

    k = first_strike(0)  # the step it strikes with room (10, or later if the scene itself is crowded)
    assert k >= 10 and first_strike(k) > k


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["hands", "gorilla", "occlude"])
def test_visual_ghosts_are_seen_but_never_touch_the_physics(kind):
    clean = _run([], PUSH, 5)
    seen = _run([kind], PUSH, 5, cover_probability=1.0, steps=[8, 8])
    assert [e["kind"] for e in seen["events"]][:1] == [kind] and seen["events"][0]["step"] == 8
    k = seen["events"][0]["step"]
    assert max((s == 255).sum() for s in seen["seg"][k : k + 10]) > 20 and (clean["seg"] != 255).all()
    assert not np.array_equal(seen["frames"], clean["frames"])
    assert np.array_equal(seen["state"], clean["state"]) and np.array_equal(seen["target"], clean["target"])
    assert seen["info"]["success"] and clean["info"]["success"]


@pytest.mark.slow
def test_occlude_hides_the_target_for_several_steps_and_covers_the_top():
    clean = _run([], PUSH, 6)
    log = _run(["occlude"], PUSH, 6, steps=[10, 10], occlude_steps=[6, 6])
    event = log["events"][0]
    hold = range(event["step"] + 4, event["step"] + 4 + event["hold"])
    visible = [(clean["seg"][t] == 2).sum() for t in hold]
    hidden = [(log["seg"][t] == 2).sum() for t in hold]
    assert min(visible) > 5 and sum(hidden) <= 0.1 * sum(visible)  # hidden for all of the 6 steps
    cover = _run(["hands"], PUSH, 6, steps=[10, 10], cover_probability=1.0, hands=[1, 1])
    top = max((s[: s.shape[0] * 3 // 10] == 255).mean() for s in cover["seg"])
    assert cover["events"][0]["cover_top"] and top > 0.9  # the whole top part of the frame


@pytest.mark.slow
def test_step_trigger_strikes_whatever_the_policy_does():
    """The same drawn step for the expert and a random policy; going_well tells them apart."""
    expert = _run(["hands"], PUSH, 7, steps=[6, 30], max_fires=1)
    random = _run(["hands"], PUSH, 7, policy="random", steps=[6, 30], max_fires=1)
    assert [e["step"] for e in expert["events"]] == [e["step"] for e in random["events"]]
    assert expert["events"][0]["going_well"] and not random["events"][0]["going_well"]
    # The paper's rule instead: the random policy is never going well, so it is never disturbed.
    assert _run(["hands"], PUSH, 7, policy="random", trigger="state", steps=[6, 30])["events"] == []


def _env(command, seed):
    env = TabletopEnv(sim={"image_size": 16})
    env.reset(seed=seed, options={"command": command})
    return env, env.unwrapped.world


@pytest.mark.slow
@pytest.mark.parametrize("command", [PUSH, PICK])
def test_going_well_reads_the_world(command):
    env, w = _env(command, 11)
    expert = ScriptedExpert(env)
    expert.reset(command)
    rest = w.position(w.target.uid)
    assert not going_well(w, rest)  # at home: not on its way yet
    obs = None
    for _ in range(8):
        obs, *_ = env.step(expert.act(obs))
    assert going_well(w, rest)  # the hand on its way, nothing failed
    # The target knocked 4 cm off where it stood (pick) or off its line (push): not going well.
    w.move_target(rest[:2] + np.array([0.04, 0.0]), 0.0)
    assert not going_well(w, rest)
    w.move_target(rest[:2], 0.0)
    assert going_well(w, rest)
    # Another object moved: latched by the world at the next step.
    d = w.distractors[0]
    w.bc.resetBasePositionAndOrientation(d.uid, (d.start + [0.0, 0.0, 0.0]) + [WRONG_MOVE + 0.05, 0, 0], [0, 0, 0, 1])
    env.step(expert.act(obs))
    assert not going_well(w, rest)
    env.close()


@pytest.mark.slow
def test_a_pick_gripper_closed_on_nothing_is_not_going_well():
    env, w = _env(PICK, 12)
    expert = ScriptedExpert(env)
    expert.reset(PICK)
    rest = w.position(w.target.uid)
    obs = None
    for _ in range(8):
        obs, *_ = env.step(expert.act(obs))
    assert going_well(w, rest)
    action = np.append(w.state()[:7], 0.0)  # close the gripper where it is, far above the target
    for _ in range(5):
        env.step(action)
    assert not going_well(w, rest)
    env.close()


@pytest.mark.slow
def test_fires_are_capped_and_come_one_at_a_time():
    log = _run(["hands"], PUSH, 6, duration=[10, 10], max_fires=2, steps=[5, 5], gap=[3, 3])
    assert [e["step"] for e in log["events"]] == [5, 18]  # 10 steps in view, then 3 steps' gap
    log = _run(["hands", "occlude"], PUSH, 6, pick_one=False, duration=[10, 10], steps=[5, 5], occlude_steps=[6, 6])
    (a, b) = log["events"]
    assert a["step"] == 5 and b["step"] >= 5 + a["duration"]  # one visual disturbance in view at a time


@pytest.mark.slow
def test_one_kind_per_episode_is_seeded():
    env = TabletopEnv(sim={"image_size": 16}, disturbance={"kinds": list(KINDS), "trigger": "state"})
    picks = []
    for seed in range(12):
        env.reset(seed=seed, options={"command": COMMANDS[0]})
        picks.append(env.disturbances.active)
    env.reset(seed=3, options={"command": COMMANDS[0]})
    assert env.disturbances.active == picks[3]
    assert all(len(a) == 1 for a in picks) and len(set(picks)) > 1
    task = COMMANDS[0].task
    assert {a[0] for a in picks} <= ({"shift", "take"} if task == "pick" else {"slide"}) | {"hands", "gorilla", "occlude"}
    env.close()


@pytest.mark.parametrize("name", ["none", "physical", "visual", "all", "hands", "gorilla", "occlude"])
def test_configs_compose_into_disturbances(name):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(overrides=[f"+disturbance={name}"])
    d = Disturbances.from_config(OmegaConf.to_container(cfg.disturbance, resolve=True))
    assert (d.kinds == ()) == (name == "none")
    d.check_tasks(["push", "pick"])  # every shipped config can strike on both tasks


def test_bad_configs_are_named():
    with pytest.raises(ValueError, match=r"unknown kinds \['wind'\].*choices: \['shift'"):
        Disturbances(kinds=["wind"])
    with pytest.raises(ValueError, match=r"disturbance.trigger='contact': choices: \['step', 'state'\]"):
        Disturbances(kinds=["hands"], trigger="contact")
    with pytest.raises(ValueError, match=r"trigger=step cannot fire \['take'\].*trigger=state"):
        Disturbances(kinds=["take"], trigger="step")
    with pytest.raises(ValueError, match=r"unknown disturbance config keys \['fire_probability'\]"):
        Disturbances.from_config({"kinds": ["hands"], "fire_probability": 0.5})
    with pytest.raises(ValueError, match=r"disturbance.steps=\[9, 3\]"):
        Disturbances(kinds=["hands"], steps=[9, 3])
    take = Disturbances(kinds=["take"], trigger="state")
    with pytest.raises(ValueError, match=r"kinds=\['take'\] cannot fire on push tasks; kinds for push: \['slide'"):
        take.check_tasks(["pick", "push"])


def test_a_kind_that_cannot_strike_the_task_fails_at_reset():
    env = TabletopEnv(sim={"image_size": 16}, disturbance={"kinds": ["take", "shift"], "trigger": "state"})
    with pytest.raises(ValueError, match="cannot fire on push tasks"):
        env.reset(seed=0, options={"command": PUSH})
    env.close()


@pytest.mark.slow
def test_episode_records_show_the_phases_and_whether_the_policy_came_back_after_a_strike():
    """Issue 11: where an episode went (its phases, repeats collapsed) and, per physical strike, whether the
    hand was at the target again and the target held again after it. The scripted expert does not replan:
    after a take it never grasps again; a slid push target it meets again on its way."""
    from tfa_lightning.rollout.runner import run_episode

    def record(kinds, command, seed):
        env = TabletopEnv(sim={"image_size": 32}, disturbance={"kinds": kinds, "trigger": "state"} if kinds else None)
        rec = run_episode(env, ScriptedExpert(env), command, seed).record()
        env.close()
        return rec

    clean = record([], PICK, 4)
    assert clean["success"] and clean["phases"] == ["approach", "grasp", "lift", "return", "done"]
    assert clean["after_physical"] == []
    taken = record(["take"], PICK, 4)
    [after] = taken["after_physical"]
    assert after["kind"] == "take" and after["step"] == taken["disturbances"][0]["step"]
    assert taken["phases"][:3] == ["approach", "grasp", "lift"] and "lift" not in taken["phases"][3:]
    assert not after["held_again"] and taken["failure"] == "not_done"
    slid = record(["slide"], PUSH, 3)
    assert slid["after_physical"][0]["reached_again"] and slid["phases"].count("push") == 2
