"""The one loop that runs a policy in the world.

Collection (the scripted expert, ``record=True``), the training callback and
eval.py all call :func:`run_episode`, so train-time and eval-time success can
never disagree (robomimic's mistake). A policy is anything with
``reset(command)`` and ``act(frame) -> float32[8]``; one that sets ``label`` in ``act`` gets that
recorded as the step's action instead of the one it sent (the scripted expert with ``noise``:
perturbed targets executed, its clean ones kept; ``sim.dart``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from tfa_lightning.core.commands import Command
from tfa_lightning.sim.disturbances import PHYSICAL


class Policy(Protocol):
    def reset(self, command: Command) -> None: ...

    def act(self, frame: np.ndarray) -> np.ndarray: ...


@dataclass
class EpisodeResult:
    """What happened in one episode; the frames only when recorded."""

    command: str
    seed: int
    success: bool  # strict: the named object's task done, arm home, no other object moved
    steps: int
    failure: str | None  # None on success, else the phase it failed in (see failure_phase)
    lenient_success: bool = False  # task done and arm home, whatever else was moved (the paper's rule)
    disturbances: list[dict[str, Any]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)  # the last step's info (without arrays)
    frames: np.ndarray | None = None  # uint8 [T, H, W, 3]
    segs: np.ndarray | None = None  # uint8 [T, H, W]
    states: np.ndarray | None = None  # float32 [T, 8]
    actions: np.ndarray | None = None  # float32 [T, 8]
    # The generator's (x', m') per step, uint8 [T, H, W, 3] each (m' None without the masked
    # branch), when evaluate() keeps them (the gorilla figure)
    reconstructions: tuple[np.ndarray, np.ndarray | None] | None = None

    def record(self) -> dict[str, Any]:
        """The per-episode record that results files keep (no arrays)."""
        return {
            "command": self.command,
            "seed": self.seed,
            "success": self.success,
            "lenient_success": self.lenient_success,
            "steps": self.steps,
            "failure": self.failure,
            "disturbances": self.disturbances,  # every strike: kind, step, going_well (sim/disturbances.py)
            "disturbed": bool(self.disturbances),
            # where it went: the target ever reached / its task ever done, the other objects it moved, and
            # whether one of those could have been the named object (a rival: the command not followed)
            "reached": bool(self.info.get("ever_reached")),
            "task_done": bool(self.info.get("ever_task_done")),
            # the task's phases in the order the episode went through them (repeats collapsed: a re-grasp
            # shows as ... lift, grasp, lift ...), and per physical strike whether the policy noticed: the
            # hand at the target again after it, the target held (pick) after it
            "phases": list(self.info.get("phases", [])),
            "after_physical": list(self.info.get("after_physical", [])),
            "moved": list(self.info.get("moved", [])),
            "rival_moved": bool(self.info.get("rival_moved")),
            # how an unfinished task ended: the most of it done (the target's push or lift as a fraction
            # of what success needs), and the longest the hand stood still (a policy's fixed point)
            "progress": round(float(self.info.get("best_progress", 0.0)), 3),
            "still_steps": int(self.info.get("still_steps", 0)),
        }


def failure_phase(info: dict[str, Any]) -> str | None:
    """Why an episode failed, from its last info: the furthest phase it reached.

    ``wrong_object`` (a distractor was moved), ``never_reached`` (the gripper never
    got to the target), ``not_done`` (reached, task not done), ``not_home``
    (done, arm not back at its start pose).
    """
    if info.get("success"):
        return None
    if info.get("wrong_object"):
        return "wrong_object"
    if info.get("ever_task_done") or info.get("task_done"):
        return "not_home"
    if info.get("ever_reached") or info.get("reached"):
        return "not_done"
    return "never_reached"


_ARRAY_KEYS = ("seg", "state")
# "Still": every arm joint's target within this of its measured angle. The arm's position control lags
# its targets, so a moving arm (the expert's demonstrations, corners included) is never this close.
STILL = 0.003  # rad


def run_episode(env, policy: Policy, command: Command, seed: int, record: bool = False) -> EpisodeResult:
    """Run ``policy`` on ``command`` in scene ``seed`` until success or the env's step limit.

    Success (strict) and lenient success are OR-ed over steps: the env terminates on
    strict success. With ``record``
    the frames, segmentation, states and the actions taken are kept (one entry
    per observed frame, action[t] taken after frame[t]; the policy's ``label`` where it sets one).
    """
    obs, info = env.reset(seed=seed, options={"command": command})
    policy.reset(command)
    frames, segs, states, actions = [], [], [], []
    ever_reached = ever_done = False
    steps = 0
    phases = [info["phase"]] if "phase" in info else []
    last_reached = last_held = -1  # the last step at which the hand was at the target / the target held (lift)
    best_progress, still, still_steps = 0.0, 0, 0
    while True:
        # A policy trained with joint sensing (needs_state) also reads the measured joints.
        act = policy.act(obs, state=info["state"]) if getattr(policy, "needs_state", False) else policy.act(obs)
        action = np.asarray(act, dtype=np.float32)
        if record:
            frames.append(obs)
            segs.append(info["seg"])
            states.append(info["state"])
            label = getattr(policy, "label", None)
            actions.append(action if label is None else np.asarray(label, dtype=np.float32))
        still = still + 1 if np.abs(action[:7] - info["state"][:7]).max() < STILL else 0
        still_steps = max(still_steps, still)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        best_progress = max(best_progress, float(info.get("progress", 0.0)))
        ever_reached |= bool(info.get("reached"))
        ever_done |= bool(info.get("task_done"))
        if info.get("reached"):
            last_reached = steps
        if info.get("phase") == "lift":
            last_held = steps
        if "phase" in info and (not phases or phases[-1] != info["phase"]):
            phases.append(info["phase"])
        if terminated or truncated:
            break
    last = {k: v for k, v in info.items() if k not in _ARRAY_KEYS}
    strikes = [d for d in info.get("disturbances", []) if d.get("kind") in PHYSICAL]
    last.update(ever_reached=ever_reached, ever_task_done=ever_done, phases=phases,
                best_progress=best_progress, still_steps=still_steps,
                after_physical=[{"kind": d["kind"], "step": int(d["step"]),
                                 "reached_again": last_reached > d["step"],
                                 "held_again": last_held > d["step"]} for d in strikes])
    success = bool(info.get("success"))
    result = EpisodeResult(
        command=command.sentence,
        seed=int(seed),
        success=success,
        steps=steps,
        failure=failure_phase(last),
        lenient_success=bool(info.get("lenient_success", success)),
        disturbances=list(info.get("disturbances", [])),
        info=last,
    )
    if record:
        result.frames = np.stack(frames)
        result.segs = np.stack(segs)
        result.states = np.stack(states).astype(np.float32)
        result.actions = np.stack(actions).astype(np.float32)
    return result
