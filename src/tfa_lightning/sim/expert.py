"""The scripted expert: inverse kinematics through task-space waypoints.

Pick: above the target, descend, close, lift, return home. Push: above the
target's left side, lower, push to the right (the camera's +u), lift, return
home. Waypoints, heights and speeds get a small seeded jitter, so demonstrations
vary but are a function of the scene seed only. The expert reads the world's true
state and ignores the frame it is given.

``blind=True`` is the command-blind floor: the same expert, knowing everything but
the command, acts on one of the scene's candidates (``world.candidates``: the
objects a command of this task could have named) drawn at random from the scene
seed, so it succeeds in about 1 / len(candidates) of the scenes.

``noise={"std", "corr"}`` is DART (``sim.dart``): the hand's planned point is offset across the
table while it acts (on pick the offset fades out over the descent and is off at the grasp and the
lift: ``Segment.noise``), and ``label`` keeps the clean joint target, which ``run_episode`` records.

``noise["miss"]`` (pick): in that share of the scenes (drawn from the seed) the first grasp closes
beside the object, moved across the fingers' closing line by more than its radius; the labels say
"close at the object", as DART's do. The expert then opens, rises, and grasps again from where the
object now is (the approach under DART, the grasp clean, as the first time). A policy cloned from
demonstrations that never reopen keeps its gripper shut after a miss (session 34: closed for 174 of
~190 steps); these show the reopening.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pybullet as p

from tfa_lightning.core.commands import Command
from tfa_lightning.sim.dart import MISS_STREAM, PlanarOffset, check_expert_noise
from tfa_lightning.sim.objects import ObjectSpec
from tfa_lightning.sim.robot import HOME_JOINTS
from tfa_lightning.sim.world import TABLE_Z, SceneObject, TabletopWorld

# The most a joint target moves in one 0.1 s step (rad) at the peak of a segment's speed profile:
# targets near the base need large joint motions for short paths (the wrist turns, the arm folds).
MAX_JOINT_STEP = 0.15
JOINT_STEP_LIMIT = 0.18  # and a hard limit where IK takes a steeper branch than its samples showed


@dataclass
class Segment:
    """One motion: to ``end`` (EE position, or None for home in joint space) in ``steps`` control steps."""

    end: np.ndarray | None
    yaw: float
    grip: float  # gripper opening at the end (linear from the previous one)
    steps: int
    track: bool = False  # push: stay behind the object's centre as it drifts across the path
    # DART's offset (sim.dart) is scaled from noise[0] at the segment's start to noise[1] at its end (the
    # same smooth profile as the motion). Pick fades it out over the descent and keeps it off through the
    # grasp and the lift: at 0.02 m a grasp under the offset missed 43-46% of picks (sessions 33-34), so the
    # kept demonstrations were the ones whose drift happened to be small at the grasp.
    noise: tuple[float, float] = (1.0, 1.0)
    # The missed grasp (expert_noise.miss): the hand's point is moved by the miss vector, scaled from miss[0]
    # to miss[1] like noise; the label stays the clean plan's, as with DART.
    miss: tuple[float, float] = (0.0, 0.0)
    replan: bool = False  # this segment and the rest are planned again from the object's pose when it begins


def _smooth(s: float) -> float:
    """Zero-velocity-at-ends profile, so 10 Hz targets give smooth motion."""
    return 0.5 - 0.5 * np.cos(np.pi * s)


# Stored in a pick dataset's settings (collect.py), so that a dataset of an older pick expert is
# refused with the settings' diff instead of mixed with new demonstrations. 2: grasp_yaw below.
# 3: DART's offset fades out over the descent and is off at the grasp (Segment.noise).
PICK_EXPERT_VERSION = 3


def grasp_yaw(object_yaw: float, spec: ObjectSpec) -> float:
    """The gripper's yaw to grasp an object at ``object_yaw``: of the yaws equivalent under the object's
    symmetry and the gripper's half turn, the one nearest home (0); a round object: 0.

    Before version 2 the wrist followed the object's random yaw modulo a half turn even for round
    objects, whose yaw no frame shows: a pick policy's wrist joint then had a target it could not see
    (its validation error 0.56-0.76 rad^2, against 0.01-0.04 for the other joints: docs/results/session10-pick/).
    """
    if spec.symmetry == 0:
        return 0.0
    period = min(np.pi, spec.symmetry)  # the object's turns and the gripper's half turn (both divide pi)
    return float((object_yaw + spec.grasp_yaw + period / 2) % period - period / 2)


class ScriptedExpert:
    """``reset(command)``, ``act(frame) -> float32[8]``; deterministic given the scene seed."""

    def __init__(self, env, speed: tuple[float, float] = (0.22, 0.30), jitter: float = 0.004,
                 blind: bool = False, noise: dict[str, float] | None = None) -> None:
        self.env = env
        noise = check_expert_noise(noise, flag="noise")
        self.noise = None if noise is None else PlanarOffset(**noise)
        self.missed = False  # this scene's first grasp is made beside the object (noise["miss"])
        self.label: np.ndarray | None = None  # the clean target of the last act, with noise (else None)
        self.speed = speed
        self.jitter = jitter
        self.blind = bool(blind)
        self.command: Command | None = None
        self.goal: SceneObject | None = None  # the object acted on: the target, or a blind guess
        self._plan: list[Segment] | None = None

    @property
    def world(self) -> TabletopWorld:
        return self.env.unwrapped.world

    def reset(self, command: Command) -> None:
        self.command = command
        self.label = None
        self._plan = None  # planned at the first act, from the scene the env has just reset

    def act(self, frame: np.ndarray | None = None) -> np.ndarray:
        if self._plan is None:
            self._start_plan()
        while self._seg < len(self._plan) and self._k >= self._plan[self._seg].steps:
            self._begin_next()
        if self._seg >= len(self._plan):  # the plan is over: hold (clean, with noise too)
            if self.noise is not None:
                self.label = self._last.astype(np.float32)
            return self._last.astype(np.float32)
        seg = self._plan[self._seg]
        self._k += 1
        s = _smooth(self._k / seg.steps)
        grip = self._grip0 + (seg.grip - self._grip0) * min(1.0, self._k / max(1, min(seg.steps, 4)))
        pos = None
        if seg.end is None:
            q = self._q0 + (HOME_JOINTS - self._q0) * s
        else:
            pos = self._pos0 + (seg.end - self._pos0) * s
            if seg.track:  # a turned box slides sideways off a straight push: steer after it
                across = np.array([-self.world.right[1], self.world.right[0], 0.0])
                pos = pos + across * ((self.world.position(self.goal.uid) - pos) @ across)
            self._cmd_pos = pos
            yaw = self._yaw0 + (seg.yaw - self._yaw0) * s
            q = self._ik(pos, yaw)
        self._last = np.append(self._limit_step(q), grip)
        if self.noise is None:
            return self._last.astype(np.float32)
        self.label = self._last.astype(np.float32)
        offset = self.noise.step() * (seg.noise[0] + (seg.noise[1] - seg.noise[0]) * s)
        if self.missed:
            offset = offset + self._miss * (seg.miss[0] + (seg.miss[1] - seg.miss[0]) * s)
        if pos is None:  # the way home is in joint space: left clean
            return self.label.copy()
        return np.append(self._limit_step(self._ik(pos + offset, yaw)), grip).astype(np.float32)

    def _ik(self, pos: np.ndarray, yaw: float) -> np.ndarray:
        """The arm's joints with the hand at ``pos``, pointing down, turned by ``yaw``."""
        return self.world.robot.ik(pos, p.getQuaternionFromEuler([np.pi, 0.0, yaw]))

    joints_for = _ik  # public: DAgger's labeller (sim.dagger) aims at the points of this plan the same way

    def plan(self) -> list[Segment]:
        """This scene's plan (made now if no act has made it yet): what the demonstration follows in
        time, and DAgger's labeller (``sim.dagger``) as a path."""
        if self._plan is None:
            self._start_plan()
        return list(self._plan)

    def _limit_step(self, q: np.ndarray) -> np.ndarray:
        """``q`` at most JOINT_STEP_LIMIT per joint from the last target (no jump across an IK branch)."""
        return self._last[:7] + np.clip(q - self._last[:7], -JOINT_STEP_LIMIT, JOINT_STEP_LIMIT)

    # ---------------------------------------------------------------- plan
    def _start_plan(self) -> None:
        w = self.world
        if self.command is None or w.command != self.command:
            raise RuntimeError("ScriptedExpert.reset(command) must name the command the env was reset with")
        self._rng = np.random.default_rng(np.random.SeedSequence([w.seed, 2]))
        if self.noise is not None:
            self.noise.reset(w.seed)
        self.goal = w.target
        self.missed = False  # drawn by _pick_plan
        if self.blind:  # its own stream: the motion jitter is the same as the sighted expert's
            guess = np.random.default_rng(np.random.SeedSequence([w.seed, 3])).integers(len(w.candidates))
            self.goal = w.candidates[int(guess)]
        self._plan = self._pick_plan() if self.command.task == "pick" else self._push_plan()
        self._pos, self._yaw, self._grip = w.home_ee.copy(), 0.0, 1.0
        self._q = HOME_JOINTS.copy()
        self._last = w.home_state.astype(np.float64)
        self._seg, self._k = -1, 0
        self._begin_next()

    def _begin_next(self) -> None:
        """Start the next segment from where the previous one ended."""
        if 0 <= self._seg < len(self._plan):
            prev = self._plan[self._seg]
            if prev.end is not None:  # a tracked segment ends where it steered to
                self._pos, self._yaw = (self._cmd_pos if prev.track else prev.end), prev.yaw
            self._grip = prev.grip
        self._seg += 1
        self._k = 0
        if self._seg < len(self._plan) and self._plan[self._seg].replan:
            self._plan[self._seg:] = self._grasp_segments(self._pos)
        self._pos0, self._yaw0, self._grip0 = self._pos.copy(), self._yaw, self._grip
        self._q0 = self._last[:7].copy()
        if self._seg < len(self._plan):  # slow a segment down until its joints move smoothly
            seg = self._plan[self._seg]
            if seg.end is None:
                path = np.stack([self._q0, HOME_JOINTS])
            else:  # the joints along the task-space path (IK is far from linear near the base)
                path = np.stack([self._q0] + [self._ik(self._pos0 + (seg.end - self._pos0) * s,
                                                       self._yaw0 + (seg.yaw - self._yaw0) * s)
                                              for s in np.linspace(0, 1, 9)[1:]])
            rate = np.abs(np.diff(path, axis=0)).max() * (len(path) - 1)  # max |dq/ds| over the path
            # the cosine profile's peak step is pi/2 times its mean step
            need = int(np.ceil(np.pi / 2 * rate / MAX_JOINT_STEP))
            if need > seg.steps:
                self._plan[self._seg] = replace(seg, steps=need)

    def _steps(self, a, b, speed_scale: float = 1.0, minimum: int = 4) -> int:
        v = self._rng.uniform(*self.speed) * speed_scale
        return max(minimum, int(np.ceil(np.linalg.norm(np.asarray(b) - np.asarray(a)) / v * self.world.control_hz)))

    def _j(self, n: int = 3) -> np.ndarray:
        return self._rng.uniform(-self.jitter, self.jitter, n)

    def _grasp_segments(self, start: np.ndarray) -> list[Segment]:
        """From ``start`` to over the object as it lies now, down, close, lift, home."""
        w, t = self.world, self.goal
        pos = w.position(t.uid)
        yaw = grasp_yaw(w.yaw(t.uid), t.spec)
        grasp = np.array([pos[0], pos[1], TABLE_Z + max(t.spec.grasp_height, 0.012)]) + self._j() * [1, 1, 0.3]
        above = grasp + [0, 0, t.spec.height + 0.07 + self._rng.uniform(0, 0.03)]
        lift = grasp + [0, 0, 0.16 + self._rng.uniform(0, 0.03)]
        home_ee = w.home_ee
        return [
            Segment(above, yaw, 1.0, self._steps(start, above)),
            Segment(grasp, yaw, 1.0, self._steps(above, grasp, 0.5), noise=(1.0, 0.0)),
            Segment(grasp, yaw, 1.0, 1, noise=(0.0, 0.0)),
            Segment(grasp, yaw, 0.0, 5, noise=(0.0, 0.0)),
            Segment(lift, yaw, 0.0, self._steps(grasp, lift, 0.6), noise=(0.0, 0.0)),
            Segment(None, 0.0, 0.0, self._steps(lift, home_ee, 0.8, minimum=8)),
        ]

    def _pick_plan(self) -> list[Segment]:
        plan = self._grasp_segments(self.world.home_ee)
        if self.noise is None or not self.noise.miss:
            return plan
        rng = np.random.default_rng(np.random.SeedSequence([self.world.seed, MISS_STREAM]))
        self.missed = bool(rng.random() < self.noise.miss)
        if not self.missed:
            return plan
        # The first close beside the object: moved across the fingers' closing line (world x turned by the
        # grasp's yaw: sim.robot) by 1-2.5 cm more than the object's radius, either side. Then the hand opens
        # as it rises 4 cm over the clean grasp point, and grasps again from where the object now lies.
        above, grasp = plan[0], plan[1]
        yaw, radius = grasp.yaw, self.goal.spec.radius
        side_draw, size_draw = rng.random(2)
        side = 1.0 if side_draw < 0.5 else -1.0
        self._miss = side * (radius + 0.01 + 0.015 * size_draw) * np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        up = grasp.end + [0, 0, 0.04]
        return [
            above,
            replace(grasp, miss=(0.0, 1.0)),
            Segment(grasp.end, yaw, 1.0, 1, noise=(0.0, 0.0), miss=(1.0, 1.0)),
            Segment(grasp.end, yaw, 0.0, 5, noise=(0.0, 0.0), miss=(1.0, 1.0)),
            Segment(up, yaw, 1.0, 6, noise=(0.0, 0.0), miss=(1.0, 0.0)),
            Segment(up, yaw, 1.0, 1, noise=(0.0, 0.0), replan=True),  # planned again: _grasp_segments(up)
        ]

    def _push_plan(self) -> list[Segment]:
        w = self.world
        t = self.goal
        pos = w.position(t.uid)
        right = w.right
        z = TABLE_Z + 0.017 + self._rng.uniform(0, 0.004)
        # The hand's wide axis (21 cm, its bottom 3.5 cm above the fingertips) along the push: across
        # it the hand is 7 cm wide, so it passes a 6 cm box beside the path that a hand turned
        # across the path (yaw pi/2) would sweep along; the front finger pushes.
        yaw = 0.0
        start = pos - right * (t.spec.radius + 0.04) + self._j() * [1, 1, 0]
        start[2] = z
        above = start + [0, 0, 0.08 + self._rng.uniform(0, 0.03)]
        end = pos + right * (0.21 + self._rng.uniform(0, 0.02)) + self._j() * [1, 0, 0]
        end[2] = z
        lift = end + [0, 0, 0.08]
        home_ee = w.home_ee
        return [
            Segment(above, yaw, 0.0, self._steps(home_ee, above)),
            Segment(start, yaw, 0.0, self._steps(above, start, 0.5)),
            Segment(end, yaw, 0.0, self._steps(start, end, 0.55), track=True),
            Segment(lift, yaw, 0.0, self._steps(end, lift, 0.6)),
            Segment(None, 0.0, 0.0, self._steps(lift, home_ee, 0.8, minimum=8)),
        ]
