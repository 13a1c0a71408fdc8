"""DAgger episodes: a trained policy acts, the expert labels (dagger.py's engine; ``sim.dagger``).

Episode ``e`` of command ``c`` runs scene ``train_seed(seed, c, e)``: the training range, with a base
seed other than the demonstrations' (``data.collect_seed``, 0), so the scenes are new to the policy and
never a validation or test scene. The policy's own actions are executed and
:class:`~tfa_lightning.sim.dagger.PathLabeller`'s targets are recorded as the episode's actions
(``run_episode``'s ``label`` hook, as DART's clean targets are), every episode kept, whether the policy
succeeded or not (that is the point: the states it fails in). The folder is a dataset like collect.py's
(episode folders, ``manifest.json``; its settings record the policy's checkpoint digest and the
labeller's settings), which train.py aggregates with the demonstrations (``data.dagger=[DIR]``).
Episodes are written atomically, so a rerun of the same command completes a killed one.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import shutil
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.core.cpu import cpu_settings
from tfa_lightning.core.files import digest, write_json_atomic
from tfa_lightning.core.pool import WorkerPool
from tfa_lightning.core.seeds import SEEDS_PER_COMMAND, train_seed
from tfa_lightning.data.episode import FORMAT_VERSION, EpisodeError, episode_name, validate_episode, write_episode
from tfa_lightning.data.manifest import MANIFEST, build_manifest
from tfa_lightning.models.mdn import check_action
from tfa_lightning.rollout.collect import check_existing, clear_dataset, remove_leftovers, scene_meta
from tfa_lightning.rollout.policies import build_policy, read_policy_checkpoint
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.dagger import LOOKAHEAD, TASKS, PathLabeller, check_lookahead
from tfa_lightning.sim.env import TabletopEnv

SUMMARY = "dagger_summary.json"
DAGGER_PY = {"out": "out", "overwrite": "overwrite"}


class DaggerPolicy:
    """``policy`` acts; ``labeller`` says what the expert would do from each state (``label``)."""

    needs_state = True

    def __init__(self, policy, labeller: PathLabeller) -> None:
        self.policy, self.labeller = policy, labeller
        self.label = None

    def reset(self, command) -> None:
        self.policy.reset(command)
        self.labeller.reset(command)
        self.label = None

    def act(self, frame, state):
        action = (self.policy.act(frame, state=state) if getattr(self.policy, "needs_state", False)
                  else self.policy.act(frame))
        self.label = self.labeller.label(state)
        return action


_WORKER: dict[str, Any] = {}


def _init_worker(sim: dict[str, Any], out: str, spec: dict[str, Any], lookahead: float,
                 settings: dict[str, Any]) -> None:
    cpu_settings(1)  # one core per worker
    env = TabletopEnv(sim=sim, disturbance=None)
    policy = DaggerPolicy(build_policy(spec, env), PathLabeller(env, lookahead))
    _WORKER.update(env=env, policy=policy, out=Path(out), settings=settings)


def _close_worker() -> None:
    if "env" in _WORKER:
        _WORKER.pop("env").close()
    _WORKER.clear()


def _run_job(job: tuple[int, int, int]) -> dict[str, Any]:
    """One episode of the policy on a training scene, the expert's labels recorded; always saved."""
    import torch

    env, policy, out = _WORKER["env"], _WORKER["policy"], _WORKER["out"]
    ci, episode, seed = job
    command = COMMANDS[ci]
    torch.manual_seed(seed)  # a sampling policy draws the same whichever worker runs the episode
    t0 = time.perf_counter()
    result = run_episode(env, policy, command, seed, record=True)
    meta = {"command": command.sentence, "task": command.task, "object": command.object,
            "colour": command.colour, "seed": seed, "command_index": ci, "attempt": episode,
            "success": result.success, "failure": result.failure, "expert": "PathLabeller",
            "dagger": _WORKER["settings"]["dagger"], **scene_meta(env)}
    write_episode(out, episode_name(ci * SEEDS_PER_COMMAND + episode), result.frames, result.segs,
                  result.states, result.actions, meta)
    return {"command": command.name, "success": result.success, "failure": result.failure,
            "steps": result.steps, "seconds": time.perf_counter() - t0}


def collect_dagger(ckpt: str | Path, out: str | Path, task: str, episodes_per_command: int, seed: int,
                   workers: int, sim: dict[str, Any], action: str | None = None, lookahead: float = LOOKAHEAD,
                   overwrite: bool = False, progress: bool = True) -> dict[str, Any]:
    """Roll the policy in ``ckpt`` out on ``episodes_per_command`` training scenes of each command of
    ``task`` and save them, the expert's labels as actions, into the dataset ``out``; return the summary."""
    from tqdm import tqdm

    t_start = time.perf_counter()
    if task not in TASKS:
        raise ValueError(f"task={task!r}: DAgger labels exist for {TASKS} only (pick's grasp is a timed event)")
    n = int(episodes_per_command)
    if not 1 <= n <= SEEDS_PER_COMMAND:
        raise ValueError(f"episodes_per_command={episodes_per_command!r}: use 1..{SEEDS_PER_COMMAND}")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers={workers!r}: use 1 or more")
    if action is not None:
        check_action(action, key="action")
    lookahead = check_lookahead(lookahead)
    path = Path(ckpt).expanduser().resolve()
    hp = read_policy_checkpoint(path, flag="ckpt")["hyper_parameters"]
    trained = {c for c in hp["data_info"].get("commands") or []}
    commands = commands_for_task(task)
    if trained and not {c.sentence for c in commands} <= trained:
        raise ValueError(f"ckpt={ckpt}: the policy was trained on {sorted(trained)}, not on every {task} command")
    if int(hp["data_info"]["image_size"]) != int(sim["image_size"]):
        raise ValueError(f"ckpt={ckpt}: the policy sees {hp['data_info']['image_size']} px frames, but "
                         f"sim.image_size={sim['image_size']}: pass the checkpoint's scale (scale=...)")
    for c in commands:  # every seed this run uses, checked before anything is written
        train_seed(int(seed), COMMANDS.index(c), n - 1)
    sim = json.loads(json.dumps(sim))
    settings = {"format_version": FORMAT_VERSION, "task": task, "seed": int(seed), "sim": sim,
                "dagger": {"policy": digest(path), "ckpt": str(path), "action": action,
                           "lookahead": float(lookahead)}}
    out = Path(out).resolve()
    if not overwrite:
        check_existing(out, settings, DAGGER_PY)
    elif out.is_dir():
        clear_dataset(out, also=(SUMMARY,))  # what a collection writes, never anything else in out
    out.mkdir(parents=True, exist_ok=True)
    remove_leftovers(out)
    names = {c.name: [episode_name(COMMANDS.index(c) * SEEDS_PER_COMMAND + e) for e in range(n)] for c in commands}
    jobs = []
    for c in commands:
        ci = COMMANDS.index(c)
        for e, name in enumerate(names[c.name]):
            try:
                validate_episode(out / name)
                continue  # written atomically: a whole one from an earlier run of these settings
            except EpisodeError:
                if (out / name).exists():  # damaged later: its seed makes it again
                    shutil.rmtree(out / name)
            jobs.append((ci, e, train_seed(int(seed), ci, e)))
    write_json_atomic(out / MANIFEST, build_manifest(settings, commands, n))  # incomplete until the end
    spec = {"kind": "checkpoint", "path": str(path), "action": action}
    records = []
    bar = tqdm(total=len(jobs), desc=f"dagger {task}", unit="ep", disable=not progress, file=sys.stderr)
    context = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    with WorkerPool(min(workers, max(1, len(jobs))), init=_init_worker,
                    initargs=(sim, str(out), spec, float(lookahead), settings), close=_close_worker,
                    context=context) as pool:
        for _, record in pool.run(_run_job, jobs, describe=lambda j: f"{COMMANDS[j[0]].sentence!r} on seed {j[2]}"):
            records.append(record)
            bar.update(1)
    bar.close()
    write_json_atomic(out / MANIFEST, build_manifest(settings, commands, n, names))
    summary = {"out": str(out), "ckpt": str(path), "task": task, "episodes_per_command": n, "seed": int(seed),
               "run": len(records), "reused": n * len(commands) - len(records),
               "policy_success": {c.name: sum(r["success"] for r in records if r["command"] == c.name)
                                  for c in commands},
               "failures": dict(Counter(r["failure"] for r in records if not r["success"])),
               "steps": sum(r["steps"] for r in records), "elapsed_s": round(time.perf_counter() - t_start, 1)}
    if records:
        write_json_atomic(out / SUMMARY, summary)
    if progress:
        print(f"dagger {out}: {summary['run']} run, {summary['reused']} reused, {summary['steps']} steps, "
              f"{summary['elapsed_s']} s; the policy succeeded in {summary['policy_success']} of {n} each; "
              f"failures {summary['failures']}")
    return summary
