"""The scripted expert through the one rollout loop: success on every command, determinism, smoothness."""

from __future__ import annotations

import numpy as np
import pytest

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.report.tables import STALL_STEPS
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert


@pytest.mark.slow
@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c.name)
def test_expert_succeeds_on_every_command(env, command):
    expert = ScriptedExpert(env)
    for seed in (11, 12):
        r = run_episode(env, expert, command, seed)
        assert r.success, (command.name, seed, r.failure, r.info)
        assert not r.info["wrong_object"]
        assert r.steps <= env.max_steps // 2, "the step limit must leave a learned policy room"
        rec = r.record()  # done, and never a stand-still a stalled policy would show
        assert rec["progress"] >= 1.0 and rec["still_steps"] < STALL_STEPS, rec


class _Hold:
    """Commands the joints where they are: the fixed point a stalled policy sits at."""

    needs_state = True

    def reset(self, command) -> None:
        pass

    def act(self, frame, state=None):
        return state


@pytest.mark.slow
def test_the_record_tells_a_stalled_hand_and_how_far_the_task_got():
    e = TabletopEnv(sim={"image_size": 16}, max_steps=25)
    rec = run_episode(e, _Hold(), COMMANDS[7], 13).record()
    e.close()
    assert rec["failure"] == "never_reached" and rec["steps"] == 25
    assert rec["still_steps"] >= 20  # all but the first steps, where the arm settles from its reset
    assert abs(rec["progress"]) < 0.05


@pytest.mark.slow
def test_same_seed_same_frames_and_actions(env):
    expert = ScriptedExpert(env)
    a = run_episode(env, expert, COMMANDS[1], 21, record=True)
    run_episode(env, expert, COMMANDS[7], 22)  # another episode in between changes nothing
    b = run_episode(env, expert, COMMANDS[1], 21, record=True)
    assert np.array_equal(a.frames, b.frames) and np.array_equal(a.actions, b.actions)
    c = run_episode(env, expert, COMMANDS[1], 23, record=True)
    assert not np.array_equal(a.actions[: len(c.actions)], c.actions[: len(a.actions)])


@pytest.mark.slow
def test_motions_are_smooth_at_10hz(env):
    r = run_episode(env, ScriptedExpert(env), COMMANDS[0], 31, record=True)
    steps = np.abs(np.diff(r.actions[:, :7], axis=0)).max()
    assert steps < 0.2, f"a joint target jumps {steps:.3f} rad in one 0.1 s step"
    assert np.abs(r.states[1:, :7] - r.actions[:-1, :7]).max() < 0.1  # the arm tracks its targets


@pytest.mark.slow
def test_grasp_assist_mode_holds_the_object_by_a_constraint():
    e = TabletopEnv(sim={"image_size": 16, "grasp_assist": True})
    w = e.unwrapped.world
    expert = ScriptedExpert(e)
    obs, _ = e.reset(seed=41, options={"command": COMMANDS[3]})
    expert.reset(COMMANDS[3])
    held = False
    for _ in range(e.max_steps):
        obs, _, terminated, truncated, info = e.step(expert.act(obs))
        held |= w.held(w.target.uid)  # in assist mode: the constraint exists
        if terminated or truncated:
            break
    assert w.grasp_mode == "assist" and held and info["success"]
    e.close()


@pytest.mark.slow
def test_blind_expert_acts_on_a_random_candidate(env):
    """The command-blind floor: the same expert on a candidate drawn from the seed, not the named one."""
    push = next(c for c in COMMANDS if c.task == "push")
    world = env.unwrapped.world
    goals = {}
    for seed in range(40):  # scenes with rivals in the strip: which one the blind expert takes
        world.reset(push, seed)
        if len(world.candidates) > 1:
            blind = ScriptedExpert(env, blind=True)
            blind.reset(push)
            blind.act()
            goals.setdefault(blind.goal is world.target, seed)
    assert set(goals) == {True, False}, "over 40 scenes the blind expert both hits and misses the target"
    hit = run_episode(env, ScriptedExpert(env, blind=True), push, goals[True])
    assert hit.success
    assert hit.record() | {"moved": [], "rival_moved": False, "reached": True, "task_done": True} == hit.record()
    miss = run_episode(env, ScriptedExpert(env, blind=True), push, goals[False])
    assert not miss.success and not miss.lenient_success and miss.failure == "wrong_object"
    # The record tells a command not followed (a rival pushed, the target never touched) from a knock.
    rec = miss.record()
    assert rec["rival_moved"] and rec["moved"] and not rec["task_done"]


def test_the_wrist_turns_only_as_far_as_the_object_shows(env):
    """grasp_yaw: the equivalent yaw nearest home under the object's symmetry and the gripper's half turn;
    a round object is grasped at yaw 0, so the wrist's target does not depend on a yaw no frame shows.
    In closed loop, picks of the round bowl at random yaws all close with the wrist where home has it."""
    from tfa_lightning.sim.expert import grasp_yaw
    from tfa_lightning.sim.objects import SPECS

    bowl, box, towel = SPECS[("red", "bowl")], SPECS[("blue", "box")], SPECS[("white", "towel")]
    assert grasp_yaw(2.5, bowl) == 0.0 and grasp_yaw(-1.0, bowl) == 0.0
    assert grasp_yaw(1.0, box) == pytest.approx(1.0 - np.pi / 2) and grasp_yaw(0.3, box) == pytest.approx(0.3)
    assert grasp_yaw(0.3, towel) == pytest.approx(0.3 + np.pi / 2 - np.pi)  # the towel is grasped across
    for spec in SPECS.values():
        for yaw in np.linspace(-np.pi, np.pi, 13):
            g = grasp_yaw(float(yaw), spec)
            assert abs(g) <= min(np.pi, spec.symmetry) / 2 + 1e-9  # round objects: exactly 0

    import pybullet as p

    command = next(c for c in COMMANDS if c.name == "pick_red_bowl")
    yaws = []
    for seed in (21, 22, 23):
        expert = ScriptedExpert(env)
        obs, _ = env.reset(seed=seed, options={"command": command})
        expert.reset(command)
        for _ in range(env.max_steps):
            action = expert.act(obs)
            obs, *_ = env.step(action)
            if action[7] < 0.5:  # the gripper closes: the hand's yaw in the world
                yaw = p.getEulerFromQuaternion(env.world.robot.ee_pose()[1])[2]
                yaws.append((yaw + np.pi / 2) % np.pi - np.pi / 2)  # the gripper's half turn
                break
    assert len(yaws) == 3 and max(abs(y) for y in yaws) < 0.1, yaws  # the object's yaws were random
