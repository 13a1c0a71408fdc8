"""The paper's disturbances (supplementary), and harder ones, struck while the task is underway.

Physical: ``shift`` (pick) moves the target 5-15 cm just as the gripper is
about to close on it; ``take`` (pick) takes it out of the gripper after a
successful grasp and puts it back on the table at a random pose; ``slide``
(push, beyond the paper) slides the target aside, or back and aside, off the pusher's path while it is pushed.
Visual (both tasks): ``hands`` are one or two skin-coloured arms that come in
from a side of the frame at a random place, wave (and sometimes walk to a
second place), and sometimes one big forearm covers the whole top part of the
frame; ``gorilla`` is a flat cutout figure standing at a random place or
walking across the table; ``occlude`` is a hand that passes over the target,
hiding it from the camera for several steps, and leaves. Visual ones are
ghosts (a visual shape, no collision shape, no mass): they never touch the
physics. One visual disturbance is in view at a time.

When a kind strikes is the ``trigger``:

- ``step``: at a step drawn from the episode seed in ``steps`` (a visual kind
  that may strike again, ``max_fires`` > 1, draws its next step after it has
  left, ``gap`` steps later). It does not depend on how the policy is doing:
  the protocol's success over all its episodes is the unconditional rate.
- ``state``: the paper's rule, a kind strikes only while the episode is going
  well (:func:`going_well`), at its moment: ``shift`` when the fingers are
  around the target, not yet holding it; ``take`` when the target is lifted in
  the gripper; ``slide`` mid-push (pushed 2-10 cm, the hand within 10 cm);
  visual kinds from their drawn step on. ``take`` has no step trigger.

Every fire is recorded in ``events`` (``{"kind", "step", "going_well", ...}``,
``going_well`` read from the world just before it struck), so a protocol can
be reported both ways: over all episodes, and the paper's rate over the
episodes that were going well when the first disturbance struck. Each
episode's randomness comes from its own stream of the seed, so the scene and
the physics of a seed are the same with or without disturbances until one
strikes.
"""

from __future__ import annotations

import inspect
from collections.abc import Iterable
from typing import Any

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from tfa_lightning.core.commands import TASKS
from tfa_lightning.sim.world import AREA, MIN_PINCH_OPENING, PICK_AREA, TABLE_Z, TabletopWorld, placement_clear

KINDS = ("shift", "take", "slide", "hands", "gorilla", "occlude")
PHYSICAL = ("shift", "take", "slide")
VISUAL = ("hands", "gorilla", "occlude")
TASK_KINDS = {"pick": ("shift", "take", *VISUAL), "push": ("slide", *VISUAL)}
TRIGGERS = ("step", "state")
STATE_ONLY = ("take",)  # needs the target in the gripper: no step can promise that
SKIN = (0.87, 0.67, 0.55, 1.0)
GORILLA = (0.13, 0.11, 0.10, 1.0)
# going_well: how far the target may be off where the task leaves it, and how much nearer
# the hand must be than at home while it is still on its way (m).
OFF_COURSE = 0.03
ON_ITS_WAY = 0.02
SLIDE_PROGRESS = (0.02, 0.10)  # slide's moment: pushed this far (m) ...
SLIDE_NEAR = 0.10  # ... with the hand this near (m, horizontally)


def going_well(world: TabletopWorld, rest: np.ndarray) -> bool:
    """The episode is going well now, read from the world state (the paper's "tries going well").

    Nothing has failed: no other object moved or held (``wrong_object``); the
    target is where the task leaves it (pick: held, done, or standing within
    ``OFF_COURSE`` of ``rest``, where it last stood, and the gripper not closed
    on nothing; push: done, or within ``OFF_COURSE`` of its line and not pushed
    back). And the hand is on its way: it has reached the target, holds it, has
    pushed it, or is at least ``ON_ITS_WAY`` nearer to it than at home.
    """
    info = world.evaluate()
    if info["wrong_object"]:
        return False
    if info["task_done"]:
        return True
    uid = world.target.uid
    pos = world.position(uid)
    if world.command.task == "pick":
        if world.held(uid):
            return True
        if np.linalg.norm(pos[:2] - rest[:2]) > OFF_COURSE or world.lift_height() > 0.01:
            return False  # knocked over, pushed away or dropped
        if world.state()[7] < MIN_PINCH_OPENING:
            return False  # the gripper closed on nothing
        progressed = info["reached"]
    else:
        moved = (pos - rest)[:2]
        along = float(moved @ world.right[:2])
        if abs(moved[0] * world.right[1] - moved[1] * world.right[0]) > OFF_COURSE or along < -OFF_COURSE:
            return False  # off its line or pushed back
        progressed = info["reached"] or world.push_progress() > 0.02
    if progressed:
        return True
    home = np.linalg.norm(world.home_ee - rest)
    return bool(np.linalg.norm(world.ee_position() - pos) <= home - ON_ITS_WAY)


class _Ghost:
    """A visual body that follows ``path(t, world) -> (pos, orn)`` for ``steps`` control steps, then vanishes."""

    def __init__(self, world: TabletopWorld, shape: int, path, steps: int) -> None:
        self.path, self.steps, self.t = path, steps, 0
        pos, orn = path(0, world)
        self.uid = world.add_ghost(shape, pos, orn)

    def step(self, world: TabletopWorld) -> bool:
        """Advance one step; False once it has left."""
        self.t += 1
        if self.t >= self.steps:
            world.remove_ghost(self.uid)
            return False
        pos, orn = self.path(self.t, world)
        world.bc.resetBasePositionAndOrientation(self.uid, pos, orn)
        return True


def _pair(key: str, value, cast=float, positive: bool = True) -> tuple:
    lo, hi = (cast(v) for v in value)
    if not (0 < lo if positive else 0 <= lo) or lo > hi:
        raise ValueError(f"disturbance.{key}={list(value)}: use [lo, hi] with {'0 <' if positive else '0 <='} lo <= hi")
    return lo, hi


class Disturbances:
    """Configured from ``conf/disturbance/*.yaml``; ``reset`` per episode, ``step`` after every control step."""

    def __init__(
        self,
        kinds: Iterable[str] = (),
        trigger: str = "step",
        pick_one: bool = True,
        max_fires: int = 1,
        steps: tuple[int, int] | list[int] = (5, 35),
        gap: tuple[int, int] | list[int] = (5, 15),
        shift_range: tuple[float, float] | list[float] = (0.05, 0.15),
        slide_range: tuple[float, float] | list[float] = (0.03, 0.08),
        hands: tuple[int, int] | list[int] = (1, 2),
        duration: tuple[int, int] | list[int] = (15, 30),
        cover_probability: float = 0.3,
        move_probability: float = 0.5,
        occlude_steps: tuple[int, int] | list[int] = (6, 12),
    ) -> None:
        kinds = tuple(kinds)
        bad = [k for k in kinds if k not in KINDS]
        if bad:
            raise ValueError(f"disturbance.kinds has unknown kinds {bad} (conf/disturbance/*.yaml); choices: {list(KINDS)}")
        if trigger not in TRIGGERS:
            raise ValueError(f"disturbance.trigger={trigger!r}: choices: {list(TRIGGERS)}")
        state_only = [k for k in kinds if k in STATE_ONLY]
        if trigger == "step" and state_only:
            raise ValueError(
                f"disturbance.trigger=step cannot fire {state_only} (it strikes a target lifted in the gripper): "
                f"use disturbance.trigger=state, or kinds among {[k for k in KINDS if k not in STATE_ONLY]}"
            )
        if int(max_fires) < 1:
            raise ValueError(f"disturbance.max_fires={max_fires}: use an int >= 1")
        self.kinds, self.trigger = kinds, trigger
        self.pick_one, self.max_fires = bool(pick_one), int(max_fires)
        self.steps, self.gap = _pair("steps", steps, int), _pair("gap", gap, int, positive=False)
        self.shift_range, self.slide_range = _pair("shift_range", shift_range), _pair("slide_range", slide_range)
        self.hands, self.duration = _pair("hands", hands, int), _pair("duration", duration, int)
        self.occlude_steps = _pair("occlude_steps", occlude_steps, int)
        if self.duration[0] < 10:
            raise ValueError(f"disturbance.duration={list(duration)}: use at least 10 steps (5 to come in, 5 to leave)")
        self.cover_probability, self.move_probability = float(cover_probability), float(move_probability)
        self.events: list[dict[str, Any]] = []
        self.active: tuple[str, ...] = ()
        self._ghosts: list[_Ghost] = []

    @classmethod
    def from_config(cls, cfg: dict[str, Any] | None) -> Disturbances:
        """From a ``conf/disturbance`` dict (None = no disturbances); unknown keys are named."""
        cfg = dict(cfg or {})
        known = list(inspect.signature(cls).parameters)
        unknown = sorted(set(cfg) - set(known))
        if unknown:
            raise ValueError(f"unknown disturbance config keys {unknown} (conf/disturbance/*.yaml); known keys: {known}")
        return cls(**cfg)

    def kinds_for(self, task: str) -> tuple[str, ...]:
        """The configured kinds that can strike on ``task`` (push | pick)."""
        return tuple(k for k in self.kinds if k in TASK_KINDS[task])

    def check_tasks(self, tasks: Iterable[str]) -> None:
        """Raise when a disturbance protocol has no kind that can strike on one of ``tasks``."""
        for task in tasks:
            if task not in TASKS:
                raise ValueError(f"task {task!r}: choices: {list(TASKS)}")
            if self.kinds and not self.kinds_for(task):
                raise ValueError(
                    f"disturbance.kinds={list(self.kinds)} cannot fire on {task} tasks; "
                    f"kinds for {task}: {list(TASK_KINDS[task])}"
                )

    # ---------------------------------------------------------------- episode
    def reset(self, world: TabletopWorld, seed: int) -> None:
        """Choose this episode's kinds (those of its task; one of them with ``pick_one``) and when they strike."""
        self.check_tasks([world.command.task])
        self.events, self._ghosts = [], []
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
        usable = list(self.kinds_for(world.command.task))
        if self.pick_one and usable:
            usable = [usable[int(self._rng.integers(len(usable)))]]
        self.active = tuple(usable)
        self._fires = {k: 0 for k in self.active}
        self._due = {k: int(self._rng.integers(self.steps[0], self.steps[1] + 1)) for k in self.active}
        self._armed = {k: True for k in self.active}
        self._rest = world.position(world.target.uid)  # where the target last stood (going_well)

    def step(self, world: TabletopWorld, step: int) -> list[dict[str, Any]]:
        """Move the ghosts, then fire every kind that is due; returns the new events."""
        self._ghosts = [g for g in self._ghosts if g.step(world)]
        new = []
        for kind in self.active:
            if self._fires[kind] >= self.max_fires or (kind in VISUAL and self._ghosts):
                continue
            if self.trigger == "step" or kind in VISUAL:
                if step < self._due[kind]:
                    continue
            elif not self._moment(world, kind):
                self._armed[kind] = True  # its moment has passed: it may strike the next time it comes
                continue
            elif not self._armed[kind]:
                continue
            well = going_well(world, self._rest)
            if self.trigger == "state" and not well:
                continue
            effect = getattr(self, f"_fire_{kind}")(world)
            if effect is None:  # no clear spot for the target now: try again at the next step
                continue
            event = {"kind": kind, "step": int(step), "going_well": well, **effect}
            self._fires[kind] += 1
            self._armed[kind] = False
            self._due[kind] = step + event.get("duration", 0) + int(self._rng.integers(self.gap[0], self.gap[1] + 1))
            if kind in PHYSICAL:
                self._rest = world.position(world.target.uid)
            new.append(event)
        self.events.extend(new)
        return new

    def _moment(self, world: TabletopWorld, kind: str) -> bool:
        """The state triggers' moments of the physical kinds."""
        t = world.target
        if kind == "shift":  # fingers around the target, not yet holding it
            ee, pos = world.ee_position(), world.position(t.uid)
            return (not world.held(t.uid) and np.linalg.norm(ee[:2] - pos[:2]) < 0.025
                    and ee[2] < pos[2] + t.spec.height + 0.01)
        if kind == "take":  # a successful grasp, lifted
            return world.held(t.uid) and world.lift_height() > 0.03
        # slide: mid-push (pushes go in jerks: the hand is near, not always touching)
        near = np.linalg.norm(world.ee_position()[:2] - world.position(t.uid)[:2]) < SLIDE_NEAR
        return bool(near and SLIDE_PROGRESS[0] <= world.push_progress() <= SLIDE_PROGRESS[1])

    # ------------------------------------------------------------ physical
    def _free_spot(self, world: TabletopWorld, propose) -> np.ndarray | None:
        """A spot ``propose()`` gives (x, y) on the table, clear of the other objects and of the hand
        (the target must not land in it); None if 300 proposals find none. Push: also with the scene
        rule's clear path from there (``world.placement_clear``), so the task stays possible strictly."""
        others = [(world.position(d.uid), d.spec.radius) for d in world.distractors]
        hand = world.finger_positions() + [world.ee_position()]
        r = world.target.spec.radius
        poses = {j + 1: (o[0], o[1], 0.0) for j, (o, _) in enumerate(others)}
        radii = [r] + [ro for _, ro in others]
        push = world.command.task == "push"
        for _ in range(300):
            xy = np.asarray(propose(), dtype=np.float64)
            inside = AREA[0][0] <= xy[0] <= AREA[0][1] and AREA[1][0] <= xy[1] <= AREA[1][1]
            clear = all(np.linalg.norm(xy - o[:2]) > r + ro + 0.02 for o, ro in others)
            path = not push or placement_clear(poses, radii, 1, 0, float(xy[0]), float(xy[1]))
            if inside and clear and path and all(np.linalg.norm(xy - f[:2]) > r + 0.025 for f in hand):
                return xy
        return None

    def _place(self, world: TabletopWorld, xy) -> None:
        world.move_target(xy, float(self._rng.uniform(-np.pi, np.pi)))

    # A physical fire returns None when it finds no clear spot: nothing is changed, and it tries again
    # at the next step (an episode it never finds room in counts as not disturbed).
    def _fire_shift(self, world: TabletopWorld) -> dict[str, Any] | None:
        start = world.position(world.target.uid)[:2]

        def propose():
            a = self._rng.uniform(-np.pi, np.pi)
            return start + self._rng.uniform(*self.shift_range) * np.array([np.cos(a), np.sin(a)])

        xy = self._free_spot(world, propose)
        if xy is None:
            return None
        held = world.held(world.target.uid)  # a step trigger may find it in the gripper
        world.release_grasp()
        self._place(world, xy)
        return {"distance": float(np.linalg.norm(xy - start)), "held": bool(held)}

    def _fire_take(self, world: TabletopWorld) -> dict[str, Any] | None:
        xy = self._free_spot(world, lambda: [self._rng.uniform(*PICK_AREA[0]), self._rng.uniform(*PICK_AREA[1])])
        if xy is None:
            return None
        world.release_grasp()
        self._place(world, xy)
        return {"to": [float(xy[0]), float(xy[1])]}

    def _fire_slide(self, world: TabletopWorld) -> dict[str, Any] | None:
        """Off the pusher's path: ``aside`` (across the push by the target's radius + 4.5 cm or more, within
        2 cm of where it was along it) or ``back_aside`` (the same across, and ``slide_range`` back against the
        push: straight back would land it in the hand, which is right behind it mid-push); the other if the
        first finds no clear spot; if neither does (rivals can fill the strip), ``elsewhere`` as far away
        and not ahead, or, in a crowded corner, ``away``: anywhere on the table, not ahead, off the path.
        ``along``: how far it moved along the push (negative: progress lost)."""
        start = world.position(world.target.uid)[:2]
        along = np.asarray(world.right[:2], dtype=np.float64)
        across = np.array([-along[1], along[0]])
        lo, hi = self.slide_range
        off_path = world.target.spec.radius + 0.045

        def off(back: tuple[float, float]):
            side = self._rng.choice([-1.0, 1.0]) * self._rng.uniform(off_path, off_path + 0.04)
            return lambda: start + across * side - along * self._rng.uniform(*back)

        def elsewhere():  # never ahead: that would push it for the policy
            a = self._rng.uniform(np.pi / 2, 3 * np.pi / 2)
            d = self._rng.uniform(off_path, off_path + 0.06)
            return start + d * (np.cos(a) * along + np.sin(a) * across)

        def away():  # a crowded corner: anywhere on the table, not ahead, off the path
            for _ in range(100):
                xy = np.array([self._rng.uniform(*AREA[0]), self._rng.uniform(*AREA[1])])
                if (xy - start) @ along <= 0.02 and np.linalg.norm(xy - start) >= off_path:
                    break
            return xy

        proposals = {"aside": off((-0.02, 0.02)), "back_aside": off((lo, hi)), "elsewhere": elsewhere, "away": away}
        order = ["aside", "back_aside"] if self._rng.random() < 0.5 else ["back_aside", "aside"]
        for mode in [*order, "elsewhere", "away"]:
            xy = self._free_spot(world, proposals[mode])
            if xy is not None:
                break
        else:
            return None
        self._place(world, xy)
        moved = xy - start
        return {"direction": mode, "along": float(moved @ along), "distance": float(np.linalg.norm(moved))}

    # -------------------------------------------------------------- visual
    def _offscreen(self, world: TabletopWorld, goal_uv, distance: float, edge: str) -> np.ndarray:
        """A point ``distance`` m from the camera just outside the frame's ``edge``, level with ``goal_uv``."""
        s, (u, v) = world.image_size, goal_uv
        uv = {"left": (-0.35 * s, v), "right": (1.35 * s, v), "bottom": (u, 1.4 * s)}[edge]
        return world.camera.unproject(*uv, distance)

    def _fire_hands(self, world: TabletopWorld) -> dict[str, Any]:
        n = int(self._rng.integers(self.hands[0], self.hands[1] + 1))
        steps = int(self._rng.integers(self.duration[0], self.duration[1] + 1))
        cover = bool(self._rng.random() < self.cover_probability)
        walk = bool(self._rng.random() < self.move_probability)
        for i in range(n):
            big = cover and i == 0
            self._ghosts.append(_Ghost(world, _hand_shape(world.bc, 2.2 if big else 1.0),
                                       self._hand_path(world, big, walk, steps), steps))
        return {"hands": n, "cover_top": cover, "walk": walk, "duration": steps}

    def _hand_path(self, world: TabletopWorld, cover: bool, walk: bool, steps: int):
        """Come in from off-screen (over 5 steps), wave about a random place (walking to a second one if
        ``walk``), leave the way it came (last 5 steps). ``cover``: a big forearm lying across the top
        part of the frame, close to the camera."""
        s, rng = world.image_size, self._rng
        if cover:
            dist = rng.uniform(0.3, 0.36)
            uv = [(s * rng.uniform(0.42, 0.58), s * rng.uniform(0.12, 0.2))]
            edge = str(rng.choice(["left", "right"]))
        else:
            dist = rng.uniform(0.55, 0.8)
            uv = [(s * rng.uniform(0.1, 0.9), s * rng.uniform(0.15, 0.85))]
            if walk:
                uv.append((s * rng.uniform(0.1, 0.9), s * rng.uniform(0.15, 0.85)))
            edge = str(rng.choice(["left", "right", "bottom"]))
        goals = [world.camera.unproject(u, v, dist) for u, v in uv]
        entry = self._offscreen(world, uv[0], dist, edge)
        phase, freq = rng.uniform(0, 2 * np.pi), rng.uniform(0.6, 1.2)
        eye = world.camera.eye

        def path(t: int, _world):
            come, leave = min(1.0, t / 5), min(1.0, max(0.0, (steps - 1 - t) / 5))
            a = min(come, leave)
            mid = goals[0] if len(goals) == 1 else goals[0] + (goals[1] - goals[0]) * _ease((t - 5) / max(1, steps - 10))
            pos = entry + (mid - entry) * _ease(a)
            wave = np.sin(phase + 2 * np.pi * freq * t / 10)
            back = entry - pos if np.linalg.norm(entry - pos) > 1e-6 else entry - mid
            orn = _facing(back, eye - pos, 0.45 * wave * a)
            return (pos + (0 if cover else 0.03 * wave) * _unit(np.cross(back, eye - pos))).tolist(), orn

        return path

    def _fire_gorilla(self, world: TabletopWorld) -> dict[str, Any]:
        steps = int(self._rng.integers(self.duration[0], self.duration[1] + 1)) * 2
        walk = bool(self._rng.random() < self.move_probability)
        x = self._rng.uniform(0.42, 0.68)
        if walk:  # across the table, from one side of the view to the other
            side = self._rng.choice([-1.0, 1.0])
            y0, y1 = 0.3 * side, -0.3 * side
        else:
            y0 = y1 = self._rng.uniform(-0.2, 0.2)
        eye = world.camera.eye

        def path(t: int, _world):
            y = y0 + (y1 - y0) * t / max(1, steps - 1)
            bob = 0.01 * abs(np.sin(np.pi * t / 3)) if walk else 0.0
            # The cutout faces the camera and leans back on its stand, square to the view ray.
            face = float(np.arctan2(eye[1] - y, eye[0] - x))
            lean = float(np.arctan2(eye[2] - 0.15, np.hypot(eye[0] - x, eye[1] - y)))
            return [x, y, TABLE_Z + bob], p.getQuaternionFromEuler([0, -lean, face])

        self._ghosts.append(_Ghost(world, _gorilla_shape(world.bc), path, steps))
        return {"walk": walk, "duration": steps}

    def _fire_occlude(self, world: TabletopWorld) -> dict[str, Any]:
        """A hand comes in from a side, stops between the camera and the target (following it) for
        ``occlude_steps`` steps, and leaves the other way."""
        hold = int(self._rng.integers(self.occlude_steps[0], self.occlude_steps[1] + 1))
        come = 4
        steps = hold + 2 * come
        above = self._rng.uniform(0.2, 0.32)  # m from the target towards the camera
        side = self._rng.choice([-1.0, 1.0])
        eye = world.camera.eye

        def over(world_):
            target = world_.position(world_.target.uid)
            ray = eye - target
            return target + ray / np.linalg.norm(ray) * above

        def path(t: int, world_):
            goal = over(world_)
            d = float(np.linalg.norm(eye - goal))
            u, v = world_.camera.pixel(goal)
            start = self._offscreen(world_, (u, v), d, "left" if side < 0 else "right")
            end = self._offscreen(world_, (u, v), d, "right" if side < 0 else "left")
            if t < come:
                pos = start + (goal - start) * _ease(t / come)
            elif t < come + hold:
                pos = goal
            else:
                pos = goal + (end - goal) * _ease((t - come - hold + 1) / come)
            return pos.tolist(), _facing(start - goal, eye - pos, 0.0)

        self._ghosts.append(_Ghost(world, _hand_shape(world.bc, 1.5), path, steps))
        return {"hold": hold, "duration": steps}


def _ease(s: float) -> float:
    """Zero speed at both ends."""
    s = min(1.0, max(0.0, float(s)))
    return 0.5 - 0.5 * np.cos(np.pi * s)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else v


def _facing(forearm, normal, wave: float) -> list[float]:
    """Orientation (x, y, z, w) of a hand whose forearm (local +x) points along ``forearm`` and whose palm
    (local z) faces ``normal`` (the camera), turned by ``wave`` rad about the palm's normal."""
    z = _unit(normal)
    x = _unit(np.asarray(forearm, dtype=np.float64) - (np.asarray(forearm) @ z) * z)
    if np.linalg.norm(x) < 0.5:  # forearm along the view ray: any direction in the image plane
        x = _unit(np.cross(z, [0.0, 0.0, 1.0]))
    x = x * np.cos(wave) + np.cross(z, x) * np.sin(wave)
    return Rotation.from_matrix(np.column_stack([x, np.cross(z, x), z])).as_quat().tolist()


def _hand_shape(bc, scale: float) -> int:
    """Forearm along +x (pointing back), palm and four fingers at the origin; skin coloured."""
    boxes = [([0.12, 0.025, 0.022], [0.14, 0, 0]), ([0.04, 0.035, 0.012], [0.0, 0, 0])]
    boxes += [([0.03, 0.006, 0.008], [-0.065, y, 0]) for y in (-0.027, -0.009, 0.009, 0.027)]
    boxes += [([0.02, 0.007, 0.008], [-0.015, 0.045, 0])]  # thumb
    return bc.createVisualShapeArray(
        shapeTypes=[p.GEOM_BOX] * len(boxes), halfExtents=[[h * scale for h in b] for b, _ in boxes],
        visualFramePositions=[[c * scale for c in o] for _, o in boxes], rgbaColors=[SKIN] * len(boxes),
    )


def _gorilla_shape(bc) -> int:
    """A flat cutout (2 mm thick, in the local y-z plane) of a standing gorilla, about 30 cm tall."""
    boxes = [
        ([0.001, 0.07, 0.075], [0, 0, 0.16]),  # torso
        ([0.001, 0.045, 0.04], [0, 0, 0.27]),  # head
        ([0.001, 0.025, 0.09], [0, 0.095, 0.13]),  # arms, long and low
        ([0.001, 0.025, 0.09], [0, -0.095, 0.13]),
        ([0.001, 0.028, 0.05], [0, 0.04, 0.05]),  # legs
        ([0.001, 0.028, 0.05], [0, -0.04, 0.05]),
    ]
    face = ([0.0015, 0.028, 0.02], [0, 0, 0.265])
    return bc.createVisualShapeArray(
        shapeTypes=[p.GEOM_BOX] * (len(boxes) + 1),
        halfExtents=[b for b, _ in boxes] + [face[0]],
        visualFramePositions=[o for _, o in boxes] + [face[1]],
        rgbaColors=[GORILLA] * len(boxes) + [(0.35, 0.3, 0.27, 1.0)],
    )
