"""Held-out scene factors (as The Colosseum benchmark's): changes the policy never trained on.

``sim.factors`` names the factors of a world (``[]`` in training and in the
benign protocol; ``python eval.py factors=[light,camera]`` runs one protocol
per factor). Each is drawn at episode start from its own stream of the scene
seed, so the objects, their poses and (except ``distractors``) the physics of a
seed are the same with or without it:

- ``light``: light from a random direction above the table (elevation 25-75
  degrees), tinted (saturation 0.2-0.5), more directional than the nominal one.
- ``table``: a table colour other than the nominal brown (random hue, RGB at
  least 0.2 away from it).
- ``camera``: the eye moved 2-5 cm in a random direction and the view turned
  1.5-4 degrees in yaw, pitch and roll (random signs).
- ``distractors``: 4 to 6 other objects in all: extra ones are added, placed by
  the world's rules, to the scene the seed gives anyway.
"""

from __future__ import annotations

import colorsys
from collections.abc import Sequence
from typing import Any

import numpy as np

FACTORS = ("light", "table", "camera", "distractors")
TABLE_RGBA = (0.47, 0.41, 0.34, 1.0)  # the nominal table
CAMERA_SHIFT = (0.02, 0.05)  # m
CAMERA_TURN = (1.5, 4.0)  # degrees, per axis
LIGHT_ELEVATION = (25.0, 75.0)  # degrees
DISTRACTORS = (4, 6)  # other objects in the scene, inclusive


def check_factors(factors: Sequence[str] | str | None, key: str = "sim.factors") -> tuple[str, ...]:
    """The factor names as a tuple; a clear error for anything else."""
    if factors is None:
        return ()
    if isinstance(factors, str):
        factors = [factors]
    names = tuple(str(f) for f in factors)
    bad = [f for f in names if f not in FACTORS]
    if bad:
        raise ValueError(f"{key}={list(names)}: unknown scene factor(s) {bad}; choices: {list(FACTORS)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{key}={list(names)}: a factor is named twice")
    return names


class SceneFactors:
    """The factors of one world; ``draw(seed)`` gives this episode's values (a dict per factor)."""

    def __init__(self, factors: Sequence[str] | str | None = ()) -> None:
        self.names = check_factors(factors)

    def __bool__(self) -> bool:
        return bool(self.names)

    def draw(self, seed: int) -> dict[str, Any]:
        # One stream per factor (its index in FACTORS): adding a factor never changes another's values.
        out = {}
        for name in self.names:
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), 3, FACTORS.index(name)]))
            out[name] = getattr(self, f"_draw_{name}")(rng)
        return out

    @staticmethod
    def _draw_light(rng) -> dict[str, Any]:
        azimuth = rng.uniform(0, 2 * np.pi)
        elevation = np.radians(rng.uniform(*LIGHT_ELEVATION))
        direction = [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)]
        colour = colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(0.2, 0.5), 1.0)
        return {"direction": [float(v) for v in direction], "colour": [float(c) for c in colour],
                "ambient": float(rng.uniform(0.55, 0.7)), "diffuse": float(rng.uniform(0.35, 0.6))}

    @staticmethod
    def _draw_table(rng) -> dict[str, Any]:
        for _ in range(100):
            rgb = np.array(colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(0.15, 0.6), rng.uniform(0.3, 0.8)))
            if np.linalg.norm(rgb - TABLE_RGBA[:3]) >= 0.2:
                return {"rgba": [*(float(c) for c in rgb), 1.0]}
        raise RuntimeError("no table colour far enough from the nominal one")  # unreachable in practice

    @staticmethod
    def _draw_camera(rng) -> dict[str, Any]:
        d = rng.normal(size=3)
        shift = d / np.linalg.norm(d) * rng.uniform(*CAMERA_SHIFT)
        turn = np.radians(rng.uniform(*CAMERA_TURN, size=3)) * rng.choice([-1.0, 1.0], size=3)
        return {"shift": [float(v) for v in shift], "turn": [float(a) for a in turn]}

    @staticmethod
    def _draw_distractors(rng) -> dict[str, Any]:
        return {"total": int(rng.integers(DISTRACTORS[0], DISTRACTORS[1] + 1)), "seed": int(rng.integers(2**31))}

    def apply_view(self, world, table: int, values: dict[str, Any]) -> None:
        """Camera pose, light and table colour of this episode (the nominal ones when not drawn)."""
        world.camera.reset_scene()
        if "camera" in values:
            world.camera.set_pose(values["camera"]["shift"], values["camera"]["turn"])
        if "light" in values:
            world.camera.set_light(**values["light"])
        if "table" in values:
            world.bc.changeVisualShape(table, -1, rgbaColor=values["table"]["rgba"])
