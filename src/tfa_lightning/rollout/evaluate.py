"""Closed-loop evaluation: many seeded episodes of one policy, in parallel worker processes.

Episodes run on ``eval_seed`` scenes of the validation or test range (``core.seeds``),
disjoint from every demonstration seed and from each other.
Each worker (spawned, one torch thread) builds its env and its policy once and
runs many episodes through :func:`run_episode`, the loop collection and
training use too. Results come back in job order (command-major), so the same
arguments give the same list whatever the number of workers.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from tfa_lightning.core.commands import COMMANDS, Command, commands_for_task, parse_command
from tfa_lightning.core.cpu import cpu_settings
from tfa_lightning.core.pool import WorkerPool
from tfa_lightning.core.seeds import eval_seed
from tfa_lightning.rollout.policies import build_policy, check_spec
from tfa_lightning.rollout.runner import EpisodeResult, run_episode
from tfa_lightning.sim.env import TabletopEnv


@dataclass(frozen=True)
class Job:
    command: str
    seed: int
    record: bool  # keep frames (videos, figures)
    reconstructions: bool  # keep the generator's x', m' per step (the gorilla figure)

    def __str__(self) -> str:
        return f"the evaluation episode of {self.command!r} on seed {self.seed}"


def resolve_commands(commands: str | Sequence[str | Command]) -> list[Command]:
    """A task name (``push``/``pick``/``all``) or a list of sentences / Commands."""
    if isinstance(commands, str):
        return list(commands_for_task(commands))
    out = [c if isinstance(c, Command) else parse_command(c) for c in commands]
    if not out:
        raise ValueError("no commands to evaluate")
    return out


def make_jobs(
    commands: Sequence[Command], episodes_per_command: int, start_seed: int, keep_frames: int, keep_reconstructions: int,
    seed_range: str = "test",
) -> list[Job]:
    if episodes_per_command < 1:
        raise ValueError(f"episodes_per_command must be >= 1, got {episodes_per_command}")
    jobs = []
    for command in commands:
        index = COMMANDS.index(command)
        for episode in range(episodes_per_command):
            i = len(jobs)
            jobs.append(Job(command.sentence, eval_seed(start_seed, index, episode, seed_range),
                            record=i < max(keep_frames, keep_reconstructions), reconstructions=i < keep_reconstructions))
    return jobs


class _KeepReconstructions:
    """Wraps a policy to collect its ``last_reconstruction`` (x', m') after every action."""

    def __init__(self, policy) -> None:
        self.policy, self.x, self.m = policy, [], []
        self.needs_state = getattr(policy, "needs_state", False)

    def reset(self, command: Command) -> None:
        self.policy.reset(command)

    def act(self, frame: np.ndarray, **kwargs) -> np.ndarray:
        action = self.policy.act(frame, **kwargs)
        x_rec, m_rec = self.policy.last_reconstruction
        self.x.append(x_rec)
        self.m.append(m_rec)
        return action

    def arrays(self) -> tuple[np.ndarray, np.ndarray | None]:
        return np.stack(self.x), None if self.m[0] is None else np.stack(self.m)


class _Worker:
    """One env and one policy, built on first use and reused for every episode of this process."""

    def __init__(self, spec: dict[str, Any], sim: dict, disturbance: dict | None, max_steps: int | None) -> None:
        self.args = spec, sim, disturbance, max_steps
        self.env = self.policy = None

    def __call__(self, job: Job) -> EpisodeResult:
        if self.env is None:
            spec, sim, disturbance, max_steps = self.args
            kwargs = {} if max_steps is None else {"max_steps": max_steps}
            self.env = TabletopEnv(sim=dict(sim), disturbance=None if disturbance is None else dict(disturbance), **kwargs)
            self.policy = build_policy(spec, self.env)
        # Everything random in an episode follows from its seed, not from the worker's history.
        torch.manual_seed(job.seed)
        if hasattr(self.policy, "reseed"):
            self.policy.reseed(job.seed)
        policy = self.policy
        if job.reconstructions:
            if not hasattr(policy, "keep_reconstructions"):
                raise ValueError(f"{type(policy).__name__} has no generator: it cannot keep reconstructions")
            policy.keep_reconstructions = True
            policy = _KeepReconstructions(policy)
        elif hasattr(policy, "keep_reconstructions"):
            policy.keep_reconstructions = False
        result = run_episode(self.env, policy, parse_command(job.command), job.seed, record=job.record)
        if job.reconstructions:
            result.reconstructions = policy.arrays()
        return result

    def close(self) -> None:
        if self.env is not None:
            self.env.close()


_WORKER: _Worker | None = None


def _init_worker(*args) -> None:
    global _WORKER
    cpu_settings(1)  # W workers on W cores; more threads only fight each other
    _WORKER = _Worker(*args)


def _close_worker() -> None:
    global _WORKER
    if _WORKER is not None:
        _WORKER.close()
    _WORKER = None


def _run_job(job: Job) -> EpisodeResult:
    assert _WORKER is not None
    return _WORKER(job)


@contextmanager
def _one_thread():
    before = torch.get_num_threads()
    cpu_settings(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def evaluate(
    policy_spec: dict[str, Any],
    commands: str | Sequence[str | Command],
    episodes_per_command: int,
    start_seed: int = 0,
    sim: dict | None = None,
    disturbance: dict | None = None,
    workers: int = 1,
    keep_frames: int = 0,
    keep_reconstructions: int = 0,
    max_steps: int | None = None,
    progress: bool = False,
    seed_range: str = "test",
) -> list[EpisodeResult]:
    """Run ``episodes_per_command`` episodes of every command; results in job order.

    ``keep_frames`` / ``keep_reconstructions``: the first N episodes also keep their
    frames (videos) / the generator's x', m' per step (the gorilla figure).
    ``workers`` <= 1 runs in this process. ``seed_range``: ``val`` (choosing, tuning) or ``test``.
    """
    spec = check_spec(policy_spec)
    jobs = make_jobs(resolve_commands(commands), episodes_per_command, start_seed, keep_frames, keep_reconstructions,
                     seed_range)
    args = (spec, dict(sim or {}), disturbance, max_steps)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc=f"rollouts ({spec['kind']})", unit="ep")
    results = []
    workers = max(1, min(int(workers), len(jobs)))
    with _one_thread(), WorkerPool(workers, init=_init_worker, initargs=args, close=_close_worker) as pool:
        for _, result in pool.run(_run_job, jobs, ordered=True):
            results.append(result)
            bar is not None and bar.update()
    if bar is not None:
        bar.close()
    return results
