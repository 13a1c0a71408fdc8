"""The policies a rollout can run, and picklable specs that build them inside a worker.

A policy spec is a plain dict, so it crosses a process boundary cheaply:

- ``{"kind": "expert"}``: the scripted expert (the ceiling of Table 1);
- ``{"kind": "blind_expert"}``: the same expert acting on a random candidate object instead
  of the named one (the command-blind floor: it knows everything but the command);
- ``{"kind": "random", "mode": "uniform"|"walk"}``: :class:`RandomPolicy` (the floor);
- ``{"kind": "checkpoint", "path": PATH, "action": None}``: a trained policy file
  (``action``: ``models.mdn.ACTIONS``, None: the model's own ``action``);
- ``{"kind": "agent_spec", "spec": agent_spec(module)}``: a live LightningModule
  (the training callback), rebuilt by ``tfa_lightning.rollout.agent.agent_from_spec``.

A trained policy's spec may add ``"ee_floor": metres`` (``eval.py ee_floor=``): its joint targets are kept
with the grasp point that high above the table at least (``sim.guard.TableFloor``; beyond the paper).

The world's true state reaches only the expert; the others see the frame alone.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tfa_lightning.core.checkpoints import read_checkpoint
from tfa_lightning.core.commands import Command
from tfa_lightning.lit.policy import load_policy as load_policy_checkpoint  # re-exported: eval.py, tests
from tfa_lightning.rollout.agent import PolicyAgent, agent_from_spec
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert
from tfa_lightning.sim.guard import TableFloor, check_floor

POLICY_KINDS = ("expert", "blind_expert", "random", "checkpoint", "agent_spec")


class RandomPolicy:
    """Random joint targets: uniform within the action bounds, or a random walk from home.

    ``home`` gives the start pose at each reset (the world knows it only once a
    scene is built). Reseeded per episode (:meth:`reseed`) so a rollout does not
    depend on which worker ran it.
    """

    def __init__(
        self,
        low: np.ndarray,
        high: np.ndarray,
        home: Callable[[], np.ndarray],
        mode: str = "uniform",
        step: float = 0.05,
        seed: int = 0,
    ) -> None:
        if mode not in ("uniform", "walk"):
            raise ValueError(f"RandomPolicy mode must be 'uniform' or 'walk', got {mode!r}")
        self.low = np.asarray(low, dtype=np.float32)
        self.high = np.asarray(high, dtype=np.float32)
        self.home, self.mode, self.step = home, mode, step
        self.reseed(seed)

    def reseed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, command: Command) -> None:
        self.current = np.asarray(self.home(), dtype=np.float32).copy()

    def act(self, frame: np.ndarray) -> np.ndarray:
        if self.mode == "uniform":
            return self.rng.uniform(self.low, self.high).astype(np.float32)
        span = self.high - self.low  # steps scaled to each joint's range
        self.current = np.clip(self.current + self.rng.normal(0.0, self.step, self.low.shape) * span, self.low, self.high)
        return self.current.astype(np.float32)


def random_policy(env, mode: str = "uniform", seed: int = 0) -> RandomPolicy:
    """A RandomPolicy within ``env``'s action bounds, walking from the world's home pose."""
    space, world = env.action_space, env.unwrapped.world
    return RandomPolicy(space.low, space.high, lambda: world.home_state, mode=mode, seed=seed)


def expert_policy(env) -> ScriptedExpert:
    return ScriptedExpert(env)


def read_policy_checkpoint(path: str | Path, flag: str = "ckpt") -> dict[str, Any]:
    """The checkpoint in ``path``, loaded safely and checked to hold a policy (``core.checkpoints``):
    raises before any work when the file is missing, unreadable or another kind (e.g. a teacher)."""
    return read_checkpoint(path, "policy", flag=flag)


def policy_model(spec: dict[str, Any]) -> dict[str, Any] | None:
    """The model config (switches such as ``use_generator``) of a trained policy's spec; None for
    the expert and the random policy."""
    if spec["kind"] == "checkpoint":
        return read_policy_checkpoint(spec["path"])["hyper_parameters"]["model"]
    if spec["kind"] == "agent_spec":
        return spec["spec"]["hparams"]["model"]
    return None


def check_spec(spec: dict[str, Any]) -> dict[str, Any]:
    """Validate a policy spec in the parent process, so a bad one fails before workers start."""
    kind = spec.get("kind") if isinstance(spec, dict) else None
    if kind not in POLICY_KINDS:
        raise ValueError(f"policy spec needs kind in {POLICY_KINDS}, got {spec!r}")
    _floor(spec, build=False)
    if kind == "checkpoint":
        read_policy_checkpoint(spec["path"])
    return spec


def _floor(spec: dict[str, Any], build: bool = True) -> TableFloor | None:
    """The spec's ``ee_floor`` checked (a trained policy's only), and built unless ``build`` is false."""
    floor = check_floor(spec.get("ee_floor"))
    if floor is not None and spec["kind"] not in ("checkpoint", "agent_spec"):
        raise ValueError(f"ee_floor={floor!r} applies to a trained policy (ckpt=...), not to policy={spec['kind']}")
    return TableFloor(floor) if floor is not None and build else None


def rerun_policies(results: str | Path):
    """What a script needs to rerun the episodes of a results file (``results.json``) with probes around the
    policies: the results, the benign world they ran in (``meta["sim"]``), the checkpoint evaluated (with
    its action rule and floor) and the scripted expert, both for that world. Seeding torch with an
    episode's seed before ``run_episode`` gives the record's episode again (``evaluate`` does the same)."""
    found = json.loads(Path(results).read_text())
    meta = found["meta"]
    env = TabletopEnv(sim=meta["sim"], disturbance=None)
    spec = {"kind": "checkpoint", "path": meta["ckpt"], "action": meta.get("action")}
    if meta.get("ee_floor") is not None:
        spec["ee_floor"] = meta["ee_floor"]
    return found, env, build_policy(spec, env), expert_policy(env)


def build_policy(spec: dict[str, Any], env):
    """The policy a spec describes, for ``env`` (called once per worker)."""
    kind = spec["kind"]
    floor = _floor(spec)
    if kind == "expert":
        return expert_policy(env)
    if kind == "blind_expert":
        return ScriptedExpert(env, blind=True)
    if kind == "random":
        return random_policy(env, mode=spec.get("mode", "uniform"))
    if kind == "checkpoint":
        return PolicyAgent(load_policy_checkpoint(spec["path"]), action=spec.get("action"), floor=floor)
    if kind == "agent_spec":
        return agent_from_spec(spec["spec"], floor=floor)
    raise ValueError(f"policy spec needs kind in {POLICY_KINDS}, got {spec!r}")
