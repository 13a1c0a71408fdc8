"""``TabletopEnv``: the gymnasium view of the world (id ``TFATabletop-v0``).

Observation: the camera's RGB frame (uint8 HxWx3). Action: the 8-vector of
joint targets (7 arm joints in rad, gripper opening in [0, 1]). Reward is 1 on
the step the episode succeeds; the step limit truncates.

Success is strict (``world.evaluate``: task done, arm home, no other object moved)
and ends the episode. Both ``success`` and ``lenient_success`` are OR-ed over steps.
An episode that pushes the target and knocks a distractor on the way is latched as
``wrong_object``: it can never succeed strictly and runs on to the step limit, so
its lenient success (which ends nothing) is still seen.
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np

from tfa_lightning.core.commands import COMMANDS, Command, parse_command
from tfa_lightning.sim.disturbances import Disturbances
from tfa_lightning.sim.world import TabletopWorld

_SIM_KEYS = tuple(inspect.signature(TabletopWorld).parameters)


class TabletopEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        sim: dict[str, Any] | None = None,
        disturbance: dict[str, Any] | None = None,
        max_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        sim = dict(sim or {})
        unknown = sorted(set(sim) - set(_SIM_KEYS))
        if unknown:
            raise ValueError(f"unknown sim config keys {unknown} (conf/sim/*.yaml); known keys: {list(_SIM_KEYS)}")
        if max_steps is not None:
            sim["max_steps"] = max_steps
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: use None or 'rgb_array'")
        self.render_mode = render_mode
        self.world = TabletopWorld(**sim)
        self.max_steps = self.world.max_steps
        self.disturbances = Disturbances.from_config(disturbance)
        s = self.world.image_size
        self.observation_space = gym.spaces.Box(0, 255, (s, s, 3), dtype=np.uint8)
        lower, upper = self.world.robot_limits()
        self.action_space = gym.spaces.Box(
            np.append(lower, 0.0).astype(np.float32), np.append(upper, 1.0).astype(np.float32), dtype=np.float32
        )
        self._frame: np.ndarray | None = None
        self._steps, self._success, self._lenient = 0, False, False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31 - 1))
        command = (options or {}).get("command")
        if command is None:  # e.g. the env checker: a command drawn from the seed
            command = COMMANDS[int(np.random.default_rng(seed).integers(len(COMMANDS)))]
        elif isinstance(command, str):
            command = parse_command(command)
        elif not isinstance(command, Command):
            raise TypeError(f"options['command'] must be a Command or a sentence, got {type(command).__name__}")
        self.world.reset(command, int(seed))
        self.disturbances.reset(self.world, int(seed))
        self._steps, self._success, self._lenient = 0, False, False
        return self._observe()

    def step(self, action):
        self.world.apply_action(action)
        self._steps += 1
        self.disturbances.step(self.world, self._steps)
        obs, info = self._observe()
        reward = float(info["success"] and not self._success)
        self._success, self._lenient = info["success"], info["lenient_success"]
        return obs, reward, info["success"], self._steps >= self.max_steps and not info["success"], info

    def _observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        rgb, seg = self.world.render()
        self._frame = rgb
        info = self.world.evaluate()
        info["success"] = bool(info["success"] or self._success)
        info["lenient_success"] = bool(info["lenient_success"] or self._lenient)
        info.update(
            step=self._steps, state=self.world.state(), seg=seg,
            disturbances=[dict(e) for e in self.disturbances.events],
        )
        return rgb, info

    def render(self) -> np.ndarray | None:
        return None if self._frame is None else self._frame.copy()

    def close(self) -> None:
        self.world.close()
