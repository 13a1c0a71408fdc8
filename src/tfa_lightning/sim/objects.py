"""Procedural objects for the eight scene objects of the vocabulary (``SCENE_OBJECTS``).

Each object is one rigid multibody built from primitive shapes, with its frame
at the centre of its footprint on the table. Colour and shape differ so that
every pair is distinguishable in a 64 x 64 frame, and every object is at most
7 cm across where the gripper (8 cm open) closes on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

RED = (0.85, 0.08, 0.08, 1.0)
WHITE = (0.96, 0.96, 0.96, 1.0)
BLUE = (0.08, 0.25, 0.95, 1.0)
BLACK = (0.05, 0.05, 0.05, 1.0)


@dataclass(frozen=True)
class ObjectSpec:
    """How an object is placed and handled."""

    radius: float  # footprint bounding circle (m), for non-overlapping placement
    height: float  # top above the table (m)
    grasp_height: float  # height of the grasp point above the table (m)
    grasp_yaw: float  # gripper yaw relative to the object's yaw (fingers close along world y at 0)
    # The turn that maps the object onto itself where the gripper closes (rad); 0: round, any yaw grasps
    # it. The expert turns the wrist only as far as this makes a frame show (expert.grasp_yaw).
    symmetry: float


SPECS: dict[tuple[str, str], ObjectSpec] = {
    ("red", "bowl"): ObjectSpec(0.034, 0.035, 0.022, 0.0, 0.0),
    ("white", "towel"): ObjectSpec(0.058, 0.022, 0.013, np.pi / 2, np.pi),
    ("blue", "ring"): ObjectSpec(0.033, 0.02, 0.013, 0.0, 0.0),
    ("black", "dumbbell"): ObjectSpec(0.06, 0.05, 0.025, np.pi / 2, np.pi),
    ("white", "plate"): ObjectSpec(0.036, 0.016, 0.013, 0.0, 0.0),
    ("red", "bubbles"): ObjectSpec(0.043, 0.02, 0.013, 0.0, np.pi / 2),
    ("blue", "box"): ObjectSpec(0.043, 0.06, 0.03, 0.0, np.pi / 2),
    ("black-and-white", "qr box"): ObjectSpec(0.043, 0.06, 0.03, 0.0, np.pi / 2),
}


def _qr_cells(face: int) -> np.ndarray:
    """1 = black: a 3 x 3 QR-like top (finder corners) and 2 x 2 checkered sides.

    PyBullet takes at most 16 coloured shapes per body, so the pattern stays coarse;
    at 64 x 64 a box is a few pixels across anyway.
    """
    if face == 0:
        return np.array([[1, 0, 1], [0, 1, 0], [1, 0, 0]])
    return np.array([[1, 0], [0, 1]]) if face % 2 else np.array([[0, 1], [1, 0]])


class _Parts:
    """Collects primitive shapes (shape, frame) for one compound body."""

    def __init__(self) -> None:
        self.col: list[dict] = []
        self.vis: list[dict] = []

    def box(self, half, pos, rgba, yaw=0.0, collide=True) -> None:
        orn = p.getQuaternionFromEuler([0, 0, yaw])
        if collide:
            self.col.append(dict(shapeType=p.GEOM_BOX, halfExtents=half, pos=pos, orn=orn))
        self.vis.append(dict(shapeType=p.GEOM_BOX, halfExtents=half, pos=pos, orn=orn, rgba=rgba))

    def cylinder(self, radius, length, pos, rgba, axis="z", collide=True) -> None:
        orn = p.getQuaternionFromEuler([np.pi / 2, 0, 0] if axis == "y" else [0, 0, 0])
        if collide:
            self.col.append(dict(shapeType=p.GEOM_CYLINDER, radius=radius, length=length, pos=pos, orn=orn))
        self.vis.append(dict(shapeType=p.GEOM_CYLINDER, radius=radius, length=length, pos=pos, orn=orn, rgba=rgba))

    def sphere(self, radius, pos, rgba) -> None:
        self.vis.append(dict(shapeType=p.GEOM_SPHERE, radius=radius, pos=pos, orn=(0, 0, 0, 1), rgba=rgba))

    def build(self, bc, mass: float, position, yaw: float) -> int:
        def shapes(parts: list[dict]) -> dict:
            return {
                "shapeTypes": [s["shapeType"] for s in parts],
                "radii": [s.get("radius", 0.0) for s in parts],
                "halfExtents": [s.get("halfExtents", [0.0, 0.0, 0.0]) for s in parts],
                "lengths": [s.get("length", 0.0) for s in parts],
            }

        col = bc.createCollisionShapeArray(
            **shapes(self.col),
            collisionFramePositions=[s["pos"] for s in self.col],
            collisionFrameOrientations=[s["orn"] for s in self.col],
        )
        vis = bc.createVisualShapeArray(
            **shapes(self.vis),
            visualFramePositions=[s["pos"] for s in self.vis],
            visualFrameOrientations=[s["orn"] for s in self.vis],
            rgbaColors=[s["rgba"] for s in self.vis],
        )
        return bc.createMultiBody(
            baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
            basePosition=position, baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]),
            baseInertialFramePosition=[0, 0, 0.008],
        )


def _ring_of_boxes(parts: _Parts, radius: float, thickness: float, height: float, z0: float, rgba, n: int = 12) -> None:
    seg = 2 * np.pi * radius / n * 0.6
    for k in range(n):
        a = 2 * np.pi * k / n
        parts.box([thickness / 2, seg, height / 2], [radius * np.cos(a), radius * np.sin(a), z0 + height / 2], rgba, yaw=a)


def _qr_tiles(parts: _Parts, half: float) -> None:
    """Black tiles just proud of the top and the four sides of a white cube (visual only)."""
    eps = 0.0006
    for face in range(5):
        cells = _qr_cells(face)
        cell = 2 * half / len(cells)
        for (i, j), black in np.ndenumerate(cells):
            if not black:
                continue
            a, b = -half + cell * (i + 0.5), -half + cell * (j + 0.5)
            if face == 0:  # top
                parts.box([cell / 2, cell / 2, eps], [a, b, 2 * half], BLACK, collide=False)
                continue
            side = [(1, 0), (-1, 0), (0, 1), (0, -1)][face - 1]
            pos = [side[0] * half if side[0] else a, side[1] * half if side[1] else a, half + b]
            ext = [eps if side[0] else cell / 2, eps if side[1] else cell / 2, cell / 2]
            parts.box(ext, pos, BLACK, collide=False)


def make_object(bc, colour: str, name: str, position, yaw: float) -> int:
    """Create scene object (colour, name) standing on the table at ``position`` (its footprint centre)."""
    key = (colour, name)
    if key not in SPECS:
        raise ValueError(f"unknown scene object {key}; known: {sorted(SPECS)}")
    parts = _Parts()
    mass = 0.15
    if name == "bowl":
        parts.cylinder(0.026, 0.006, [0, 0, 0.003], (0.55, 0.04, 0.04, 1.0))
        _ring_of_boxes(parts, 0.028, 0.01, 0.035, 0.0, RED, n=14)
    elif name == "towel":
        parts.box([0.024, 0.055, 0.011], [0, 0, 0.011], WHITE)
        parts.box([0.0245, 0.004, 0.0112], [0, 0.035, 0.011], (0.8, 0.8, 0.8, 1.0), collide=False)  # folded seam
    elif name == "ring":
        _ring_of_boxes(parts, 0.025, 0.014, 0.02, 0.0, BLUE, n=12)
    elif name == "dumbbell":
        parts.cylinder(0.01, 0.09, [0, 0, 0.025], BLACK, axis="y")
        for y in (-0.045, 0.045):
            parts.cylinder(0.025, 0.022, [0, y, 0.025], BLACK, axis="y")
        mass = 0.3
    elif name == "plate":
        parts.cylinder(0.034, 0.016, [0, 0, 0.008], WHITE)
        parts.cylinder(0.022, 0.0005, [0, 0, 0.0162], (0.88, 0.88, 0.88, 1.0), collide=False)  # the well
    elif name == "bubbles":
        parts.box([0.03, 0.03, 0.007], [0, 0, 0.007], RED)
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                parts.sphere(0.008, [0.019 * i, 0.019 * j, 0.013], (1.0, 0.55, 0.55, 1.0))
    elif name == "box":
        parts.box([0.03, 0.03, 0.03], [0, 0, 0.03], BLUE)
    elif name == "qr box":
        parts.box([0.03, 0.03, 0.03], [0, 0, 0.03], WHITE)
        _qr_tiles(parts, half=0.03)
    uid = parts.build(bc, mass, position, yaw)
    bc.changeDynamics(uid, -1, lateralFriction=0.6, spinningFriction=0.002, rollingFriction=0.0)
    return uid
