"""Noise injected into the expert's execution, clean labels recorded (DART, Laskey et al., CoRL 2017).

A policy cloned from clean demonstrations has only seen the expert's own states; a small error
in closed loop takes it to states no demonstration shows (the hand a little off the box, close to
a neighbour), and the errors compound. DART collects with the expert's motion perturbed while it
acts and records the expert's *clean* joint target as the label: the frames then show states off
the expert's path, and the labels say how the expert gets back onto it (its targets are IK
solutions of absolute points of its plan, so the next clean target is the correction).

The perturbation is an offset of the hand's planned point across the table (x, y; the height is
left alone: a push finger 1.7 cm above the table that rises rides over a flat object, and joint
noise of 0.01 rad already failed 2 of 12 pushes that way). It is an Ornstein-Uhlenbeck process,
``offset <- corr * offset + std * sqrt(1 - corr**2) * N(0, 1)`` per step and axis, so its
stationary spread is ``std`` metres and it drifts over about ``1 / (1 - corr)`` steps, the way a
policy's error does, instead of shaking at 10 Hz. The expert scales it per segment of its plan
(``sim.expert.Segment.noise``): on pick it fades out over the descent, so the hand closes where the
plan grasps (at the full 2 cm offset 43-46% of picks missed, sessions 33-34, and the demonstrations
kept were the lucky draws). It is drawn from the scene seed (a stream of its own), so a noisy
demonstration is a function of the seed, like a clean one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

NOISE_STREAM = 4  # SeedSequence([scene seed, 4]): apart from the expert's motion jitter (2) and blind guess (3)
MISS_STREAM = 5  # SeedSequence([scene seed, 5]): whether and where a pick demonstration's first grasp misses
MAX_STD = 0.05  # m: more than an object's half width takes the hand to the next object


def check_expert_noise(noise: Any, flag: str = "expert_noise") -> dict[str, float] | None:
    """``{"std": metres, "corr": per-step correlation[, "miss": fraction]}`` checked; None when off (std 0
    and no miss). ``miss`` (pick only, ``sim.expert``): the share of demonstrations whose first close is
    made beside the object and then made again; it is kept only when above 0, so a dataset collected
    before it existed keeps its settings."""
    if noise is None:
        return None
    if not isinstance(noise, dict) or not {"std", "corr"} <= set(noise) <= {"std", "corr", "miss"}:
        raise ValueError(f"{flag}={noise!r}: give both {flag}.std (m, 0 = off) and {flag}.corr (0 <= corr < 1), "
                         f"and {flag}.miss (0 to 1) if you want it")
    try:
        std, corr, miss = float(noise["std"]), float(noise["corr"]), float(noise.get("miss") or 0.0)
    except (TypeError, ValueError):
        raise ValueError(f"{flag}={noise!r}: {flag}.std, {flag}.corr and {flag}.miss must be numbers") from None
    if not 0.0 <= std <= MAX_STD:
        raise ValueError(f"{flag}.std={noise['std']!r}: use 0 (off) to {MAX_STD} m")
    if not 0.0 <= corr < 1.0:
        raise ValueError(f"{flag}.corr={noise['corr']!r}: use 0 <= corr < 1 (0: a new offset every step)")
    if not 0.0 <= miss <= 1.0:
        raise ValueError(f"{flag}.miss={noise['miss']!r}: use 0 (off) to 1 (every pick demonstration misses first)")
    if std == 0.0 and miss == 0.0:
        return None
    return {"std": std, "corr": corr, **({"miss": miss} if miss else {})}


class PlanarOffset:
    """The hand's (x, y, 0) offset from its planned point, one step at a time; zero at each reset."""

    def __init__(self, std: float, corr: float, miss: float = 0.0) -> None:
        self.std, self.corr = float(std), float(corr)
        self.miss = float(miss)  # the pick expert's share of first grasps made beside the object (sim.expert)
        self.reset(0)

    @property
    def settings(self) -> dict[str, float]:
        """What a dataset records of it (``expert_noise`` in an episode's meta)."""
        return {"std": self.std, "corr": self.corr, **({"miss": self.miss} if self.miss else {})}

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), NOISE_STREAM]))
        self.offset = np.zeros(3)  # the first target is the expert's own: every episode starts on its path

    def step(self) -> np.ndarray:
        """The offset for this step, then the next one drawn."""
        now = self.offset.copy()
        self.offset[:2] = self.corr * self.offset[:2] + self.std * np.sqrt(1.0 - self.corr ** 2) * self._rng.standard_normal(2)
        return now
