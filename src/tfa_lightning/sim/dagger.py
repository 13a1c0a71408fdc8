"""The expert's label from wherever the arm is: DAgger's relabelling (Ross, Gordon, Bagnell, AISTATS 2011).

A cloned policy, even from DART demonstrations, reaches states no demonstration shows: on push,
its hand goes down behind the target on a shorter path than the expert's and then stands still
there (session 27: 17 of 41 unfinished pushes; session 30's frames). DAgger rolls the policy out and
asks the expert, at each state the policy visited, what it would do from there; training on those
labels teaches the way out of the policy's own mistakes.

The scripted expert plans once, for a scene, and then replays its plan in time, so it cannot be asked
"what now?" from an arbitrary pose. :class:`PathLabeller` answers it from the same plan read as a
path: the end-effector polyline home -> above -> push start -> push end -> lift (the plan of
``ScriptedExpert`` for this scene seed, the one its demonstration followed), then home in joint space.
From the arm's measured pose it takes the nearest point of that path, never behind the last one
(monotone, so a phase is not done twice) and never past the push further than the target has been
pushed (the label does not skip the push), and labels the inverse kinematics of the point
``lookahead`` steps of the expert's own speed further on, from the current joints, within the
expert's per-step joint limit. On the expert's own clean states it gives back the expert's targets
(``tests/test_dagger.py``).

Push only: pick's grasp is a timed event (close, wait, lift), not a path.
"""

from __future__ import annotations

import numpy as np

from tfa_lightning.core.commands import Command
from tfa_lightning.sim.expert import JOINT_STEP_LIMIT, ScriptedExpert
from tfa_lightning.sim.robot import HOME_JOINTS
from tfa_lightning.sim.world import PUSH_DISTANCE

LOOKAHEAD = 1.5  # steps of the expert's speed along its path (session 31: 1.5 and 2 finish pushes alike, 1.5 agrees
                 # closer with the expert on its own states; tests/test_dagger.py checks 1.5)
PUSH_SLACK = 0.06  # m: how far the label may run along the push ahead of the target's own travel (the start is 4 cm behind it)
HOME_STEP = 0.08  # rad per step on the way home (joint space), about the expert's own
TASKS = ("push",)


def check_lookahead(lookahead) -> float:
    try:
        v = float(lookahead)
    except (TypeError, ValueError):
        v = float("nan")
    if not v > 0:
        raise ValueError(f"lookahead={lookahead!r}: use a number of steps > 0 (default {LOOKAHEAD})")
    return v


class PathLabeller:
    """``reset(command)``, then ``label(state) -> float32[8]``: the expert's joint target from the
    arm's current pose (``state`` is the measured joints and gripper, ``info["state"]``)."""

    def __init__(self, env, lookahead: float = LOOKAHEAD) -> None:
        self.env = env
        self.lookahead = check_lookahead(lookahead)
        self.expert = ScriptedExpert(env)
        self._points: np.ndarray | None = None

    @property
    def world(self):
        return self.env.unwrapped.world

    def reset(self, command: Command) -> None:
        if command.task not in TASKS:
            raise ValueError(f"DAgger labels exist for {TASKS} only, not {command.sentence!r} "
                             "(pick's grasp is a timed event, not a path)")
        self.expert.reset(command)
        self._points = None

    def _build(self) -> None:
        """The scene's plan as a path (points, the arc length at each, the expert's step length per segment)."""
        plan = self.expert.plan()
        w = self.world
        points, steps = [w.home_ee.copy()], []
        for seg in plan:
            if seg.end is None:  # home, in joint space: the path ends at the lift
                break
            points.append(np.asarray(seg.end, dtype=np.float64))
            steps.append(seg.steps)
        self._points = np.stack(points)
        lengths = np.linalg.norm(np.diff(self._points, axis=0), axis=1)
        self._arc = np.concatenate([[0.0], np.cumsum(lengths)])
        self._step_len = lengths / np.maximum(np.asarray(steps, dtype=np.float64), 1.0)
        self._push = next(i for i, seg in enumerate(plan) if seg.track)  # the push segment's index
        self._s = 0.0
        self._done = False  # the push has been done (it may have been by the policy before the labeller is asked)

    def _point(self, s: float) -> tuple[np.ndarray, int]:
        """The path's point at arc length ``s`` and its segment."""
        i = int(np.clip(np.searchsorted(self._arc, s, side="right") - 1, 0, len(self._arc) - 2))
        f = (s - self._arc[i]) / max(self._arc[i + 1] - self._arc[i], 1e-9)
        return self._points[i] + (self._points[i + 1] - self._points[i]) * np.clip(f, 0.0, 1.0), i

    def _nearest(self, ee: np.ndarray, lo: float, hi: float) -> float:
        """The arc length in [lo, hi] of the path point nearest ``ee``."""
        best, best_d = lo, np.inf
        for i in range(len(self._arc) - 1):
            a, b = self._arc[i], self._arc[i + 1]
            if b < lo or a > hi:
                continue
            d = self._points[i + 1] - self._points[i]
            f = float(np.clip((ee - self._points[i]) @ d / max(d @ d, 1e-12), 0.0, 1.0))
            s = float(np.clip(a + f * (b - a), max(a, lo), min(b, hi)))
            dist = float(np.linalg.norm(self._point(s)[0] - ee))
            if dist < best_d:
                best, best_d = s, dist
        return best

    def label(self, state: np.ndarray) -> np.ndarray:
        if self._points is None:
            self._build()
        w = self.world
        q = np.asarray(state[:7], dtype=np.float64)
        target = w.position(self.expert.goal.uid)
        pushed = w.push_progress()
        self._done |= pushed >= PUSH_DISTANCE
        # not past the push further than the target has gone, until the push is done
        cap = np.inf if self._done else self._arc[self._push] + max(pushed, 0.0) + PUSH_SLACK
        self._s = max(self._s, self._nearest(w.ee_position(), self._s, max(self._s, cap)))
        _, seg = self._point(self._s)
        ahead = self._s + self.lookahead * self._step_len[seg]
        if ahead >= self._arc[-1]:  # the lift in reach: home in joint space from here on, as the expert goes
            self._s = self._arc[-1]
            home = HOME_JOINTS - q  # all joints together, on the straight line the expert takes
            return np.append(q + home * min(1.0, HOME_STEP / max(np.abs(home).max(), 1e-9)), 0.0).astype(np.float32)
        pos, seg_ahead = self._point(ahead)
        if seg_ahead == self._push:  # the push steers after a box that slides across its path
            across = np.array([-w.right[1], w.right[0], 0.0])
            pos = pos + across * ((target - pos) @ across)
        goal = self.expert.joints_for(pos, 0.0)
        return np.append(q + np.clip(goal - q, -JOINT_STEP_LIMIT, JOINT_STEP_LIMIT), 0.0).astype(np.float32)
