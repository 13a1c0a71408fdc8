"""The paper's disturbances (supplementary), applied while an episode is going well.

Physical (pick only): ``shift`` moves the target 5-15 cm just as the gripper is
about to close on it; ``take`` takes it out of the gripper after a successful
grasp and puts it back on the table at a random pose. Visual (both tasks):
``hands`` are one or two skin-coloured arms that enter at random places, wave,
and sometimes cover the top part of the frame; ``gorilla`` is a flat cutout
figure standing or moving in view. Visual ones are ghosts (a visual shape, no
collision shape, no mass) so they can never touch the physics.

Each kind fires only when its trigger holds, at most ``max_fires`` times per
episode; its randomness comes from its own stream of the episode seed, so the
scene and the physics of a seed are the same with or without disturbances.
Every fire is recorded in ``events`` ({"kind", "step", ...}).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet as p

from tfa_lightning.sim.camera import EYE
from tfa_lightning.sim.world import AREA, PICK_AREA, TABLE_Z, TabletopWorld

KINDS = ("shift", "take", "hands", "gorilla")
PHYSICAL = ("shift", "take")
SKIN = (0.87, 0.67, 0.55, 1.0)
GORILLA = (0.13, 0.11, 0.10, 1.0)


class _Ghost:
    """A visual body that follows a scripted path for ``steps`` control steps, then vanishes."""

    def __init__(self, world: TabletopWorld, shape: int, path, steps: int) -> None:
        self.world, self.path, self.steps, self.t = world, path, steps, 0
        pos, orn = path(0)
        self.uid = world.add_ghost(shape, pos, orn)

    def step(self) -> bool:
        """Advance one step; False once it has left."""
        self.t += 1
        if self.t >= self.steps:
            self.world.remove_ghost(self.uid)
            return False
        pos, orn = self.path(self.t)
        self.world.bc.resetBasePositionAndOrientation(self.uid, pos, orn)
        return True


class Disturbances:
    """Configured from ``conf/disturbance/*.yaml``; ``reset`` per episode, ``step`` after every control step."""

    def __init__(
        self,
        kinds: list[str] | tuple[str, ...] = (),
        pick_one: bool = True,
        max_fires: int = 1,
        fire_probability: float = 1.0,
        shift_range: tuple[float, float] | list[float] = (0.05, 0.15),
        hands: tuple[int, int] | list[int] = (1, 2),
        duration: tuple[int, int] | list[int] = (15, 30),
        cover_probability: float = 0.3,
        move_probability: float = 0.5,
    ) -> None:
        bad = [k for k in kinds if k not in KINDS]
        if bad:
            raise ValueError(f"disturbance.kinds has unknown kinds {bad} (conf/disturbance/*.yaml); use some of {KINDS}")
        lo, hi = shift_range
        if not 0 < lo <= hi:
            raise ValueError(f"disturbance.shift_range={list(shift_range)}: use [lo, hi] with 0 < lo <= hi (m)")
        self.kinds = tuple(kinds)
        self.pick_one, self.max_fires = bool(pick_one), int(max_fires)
        self.fire_probability = float(fire_probability)
        self.shift_range = (float(lo), float(hi))
        self.hands = (int(hands[0]), int(hands[1]))
        self.duration = (int(duration[0]), int(duration[1]))
        self.cover_probability, self.move_probability = float(cover_probability), float(move_probability)
        self.events: list[dict[str, Any]] = []
        self.active: tuple[str, ...] = ()
        self._ghosts: list[_Ghost] = []

    def reset(self, world: TabletopWorld, seed: int) -> None:
        """Choose this episode's kinds (those that apply to its task; one of them with ``pick_one``)."""
        self.events, self._ghosts = [], []
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
        usable = [k for k in self.kinds if world.command.task == "pick" or k not in PHYSICAL]
        if self.pick_one and usable:
            usable = [usable[int(self._rng.integers(len(usable)))]]
        self.active = tuple(usable)
        self._fires = {k: 0 for k in self.active}
        self._armed = {k: True for k in self.active}

    def step(self, world: TabletopWorld, step: int) -> list[dict[str, Any]]:
        """Move the ghosts, then fire every kind whose trigger holds; returns the new events."""
        self._ghosts = [g for g in self._ghosts if g.step()]
        new = []
        for kind in self.active:
            holds = self._trigger(world, kind)
            if not holds:
                self._armed[kind] = True  # re-arm once the trigger stops holding
                continue
            if not self._armed[kind] or self._fires[kind] >= self.max_fires or self._ghosts:
                continue
            if kind not in PHYSICAL and self._rng.random() >= self.fire_probability:
                continue
            event = {"kind": kind, "step": int(step), **getattr(self, f"_fire_{kind}")(world)}
            self._fires[kind] += 1
            self._armed[kind] = False
            new.append(event)
        self.events.extend(new)
        return new

    # ------------------------------------------------------------- triggers
    def _trigger(self, world: TabletopWorld, kind: str) -> bool:
        t = world.target
        if kind == "shift":  # fingers around the target, not yet holding it
            ee, pos = world.ee_position(), world.position(t.uid)
            return (not world.held(t.uid) and np.linalg.norm(ee[:2] - pos[:2]) < 0.025
                    and ee[2] < pos[2] + t.spec.height + 0.01)
        if kind == "take":  # a successful grasp, lifted
            return world.held(t.uid) and world.lift_height() > 0.03
        # visual: the arm is at the target, about to do the task
        return world.reached()

    # ---------------------------------------------------------------- fires
    def _free_spot(self, world: TabletopWorld, near=None) -> tuple[np.ndarray, float]:
        """A table spot (x, y) and yaw clear of the distractors and the fingers; ``near`` + shift_range if given."""
        others = [(world.position(d.uid), d.spec.radius) for d in world.distractors]
        fingers = world.finger_positions()
        r = world.target.spec.radius
        for _ in range(500):
            if near is None:
                xy = np.array([self._rng.uniform(*PICK_AREA[0]), self._rng.uniform(*PICK_AREA[1])])
            else:
                a, d = self._rng.uniform(-np.pi, np.pi), self._rng.uniform(*self.shift_range)
                xy = near[:2] + d * np.array([np.cos(a), np.sin(a)])
            inside = AREA[0][0] <= xy[0] <= AREA[0][1] and AREA[1][0] <= xy[1] <= AREA[1][1]
            clear = all(np.linalg.norm(xy - o[:2]) > r + ro + 0.02 for o, ro in others)
            if inside and clear and all(np.linalg.norm(xy - f[:2]) > r + 0.025 for f in fingers):
                return xy, float(self._rng.uniform(-np.pi, np.pi))
        raise RuntimeError(f"no free table spot for the {world.target.name} (seed {world.seed})")

    def _fire_shift(self, world: TabletopWorld) -> dict[str, Any]:
        start = world.position(world.target.uid)
        xy, yaw = self._free_spot(world, start)
        world.move_target(xy, yaw)
        return {"distance": float(np.linalg.norm(xy - start[:2]))}

    def _fire_take(self, world: TabletopWorld) -> dict[str, Any]:
        world.release_grasp()
        xy, yaw = self._free_spot(world)
        world.move_target(xy, yaw)
        return {"to": [float(xy[0]), float(xy[1])]}

    def _fire_hands(self, world: TabletopWorld) -> dict[str, Any]:
        n = int(self._rng.integers(self.hands[0], self.hands[1] + 1))
        steps = int(self._rng.integers(self.duration[0], self.duration[1] + 1))
        cover = bool(self._rng.random() < self.cover_probability)
        for i in range(n):
            big = cover and i == 0
            shape = _hand_shape(world.bc, 2.2 if big else 1.0)
            self._ghosts.append(_Ghost(world, shape, self._hand_path(world, big), steps))
        return {"hands": n, "cover_top": cover, "duration": steps}

    def _hand_path(self, world: TabletopWorld, cover: bool):
        """Enter from outside the frame, wave about a random point (near the camera when covering)."""
        cam, s = world.camera, world.image_size
        if cover:  # close to the camera over the top part of the frame
            goal = cam.unproject(s * self._rng.uniform(0.35, 0.65), s * self._rng.uniform(0.12, 0.25), 0.45)
        else:
            goal = cam.unproject(s * self._rng.uniform(0.1, 0.9), s * self._rng.uniform(0.15, 0.85), 0.75)
        side = self._rng.choice([-1.0, 1.0])
        entry = goal + np.array([0.0, 0.6 * side, 0.15])
        yaw = float(np.arctan2(side, 0.0))  # the forearm points back to where it came from
        phase, freq = self._rng.uniform(0, 2 * np.pi), self._rng.uniform(0.6, 1.2)
        enter = 5

        def path(t: int):
            a = min(1.0, t / enter)
            wave = 0.04 * np.sin(phase + 2 * np.pi * freq * t / 10)
            pos = entry + (goal - entry) * (0.5 - 0.5 * np.cos(np.pi * a)) + np.array([wave, 0, 0])
            orn = p.getQuaternionFromEuler([0.3 * np.sin(phase + t), 0.0, yaw + 0.4 * wave / 0.04])
            return pos.tolist(), orn

        return path

    def _fire_gorilla(self, world: TabletopWorld) -> dict[str, Any]:
        steps = int(self._rng.integers(self.duration[0], self.duration[1] + 1)) * 2
        moving = bool(self._rng.random() < self.move_probability)
        x = self._rng.uniform(0.45, 0.65)
        y0 = self._rng.uniform(-0.2, 0.2)
        speed = self._rng.choice([-1.0, 1.0]) * self._rng.uniform(0.01, 0.02) if moving else 0.0
        eye = np.array(EYE)
        # The cutout faces the camera and leans back on its stand, square to the view ray.
        face = float(np.arctan2(eye[1] - y0, eye[0] - x))
        lean = float(np.arctan2(eye[2] - 0.15, np.hypot(eye[0] - x, eye[1] - y0)))

        def path(t: int):
            y = float(np.clip(y0 + speed * t, -0.25, 0.25))
            return [x, y, TABLE_Z], p.getQuaternionFromEuler([0, -lean, face])

        self._ghosts.append(_Ghost(world, _gorilla_shape(world.bc), path, steps))
        return {"moving": moving, "duration": steps}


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
