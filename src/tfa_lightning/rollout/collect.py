"""Collect expert demonstrations into a dataset folder (collect.py's engine).

Determinism and resumability come from naming: attempt ``a`` of command ``c``
(``COMMANDS`` index) runs scene ``train_seed(seed, c, a)`` and, if the expert
succeeds, becomes ``episode_{c * SEEDS_PER_COMMAND + a:06d}``. A dataset of N
per command is exactly the first N successful attempts of each command.
Attempts run in rounds: each round tries, per command, the lowest untried
attempts still able to change which attempts are the first N successes, so the
result is the same whatever the number of workers or where an earlier run was
killed. Episodes are written atomically (``episode.write_episode``), so
a killed run leaves only hidden temp folders, which the next run removes.
"""

from __future__ import annotations

import fcntl
import json
import math
import multiprocessing as mp
import shutil
import sys
import time
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import cv2

from tfa_lightning.core.commands import COMMANDS, Command, commands_for_task
from tfa_lightning.core.seeds import SEEDS_PER_COMMAND, train_seed
from tfa_lightning.data.episode import (
    FORMAT_VERSION,
    TMP_PREFIX,
    EpisodeError,
    episode_index,
    episode_name,
    validate_episode,
    write_episode,
)
from tfa_lightning.data.manifest import (
    MANIFEST,
    ManifestError,
    build_manifest,
    read_manifest,
    settings_hash,
    write_json_atomic,
)
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert

SUMMARY = "collect_summary.json"
LOCK = ".collect.lock"

Job = tuple[int, int]  # (command index in COMMANDS, attempt)


def name_of(job: Job) -> str:
    return episode_name(job[0] * SEEDS_PER_COMMAND + job[1])


def job_of(name: str) -> Job:
    return divmod(episode_index(name), SEEDS_PER_COMMAND)


# ---------------------------------------------------------------- one worker (a process, or the caller when workers=1)

_WORKER: dict[str, Any] = {}


def _init_worker(sim: dict[str, Any], out: str, seed: int) -> None:
    cv2.setNumThreads(1)  # one core per worker; W workers use W cores
    env = TabletopEnv(sim=sim, disturbance=None)
    _WORKER.update(env=env, expert=ScriptedExpert(env), out=Path(out), seed=seed)


def _close_worker() -> None:
    if "env" in _WORKER:
        _WORKER.pop("env").close()
    _WORKER.clear()


def _scene_meta(env) -> dict[str, Any]:
    world = env.unwrapped.world
    return {"renderer": world.renderer, "distractors": [f"{d.colour} {d.name}" for d in world.distractors]}


def _run_chunk(jobs: list[Job]) -> list[dict[str, Any]]:
    """Run the expert on each job; save the successes; return one record per job."""
    env, expert, out, base = _WORKER["env"], _WORKER["expert"], _WORKER["out"], _WORKER["seed"]
    records = []
    for ci, attempt in jobs:
        command = COMMANDS[ci]
        seed = train_seed(base, ci, attempt)
        t0 = time.perf_counter()
        result = run_episode(env, expert, command, seed, record=True)
        if result.success:
            meta = {"command": command.sentence, "task": command.task, "object": command.object,
                    "colour": command.colour, "seed": seed, "command_index": ci, "attempt": attempt,
                    "success": True, "expert": type(expert).__name__, **_scene_meta(env)}
            write_episode(out, name_of((ci, attempt)), result.frames, result.segs, result.states,
                          result.actions, meta)
        records.append({"job": (ci, attempt), "success": result.success, "failure": result.failure,
                        "steps": result.steps, "seconds": time.perf_counter() - t0})
    return records


# ---------------------------------------------------------------- the dataset folder


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            flat.update(_flatten(v, f"{prefix}{k}."))
        else:
            flat[f"{prefix}{k}"] = v
    return flat


def _settings_diff(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    a, b = _flatten(old), _flatten(new)
    return [f"{k}: {a.get(k, '<unset>')!r} (dataset) vs {b.get(k, '<unset>')!r} (asked)"
            for k in sorted(set(a) | set(b)) if a.get(k, "<unset>") != b.get(k, "<unset>")]


def _clear(out: Path) -> None:
    """Remove what collect writes (never anything else in ``out``)."""
    for p in out.iterdir():
        if p.name in (MANIFEST, SUMMARY, "masks") or p.name.startswith(("episode_", TMP_PREFIX, f".{MANIFEST}")):
            shutil.rmtree(p) if p.is_dir() else p.unlink()


def _remove_leftovers(out: Path) -> int:
    """Temp folders/files of killed writers."""
    leftovers = [p for p in out.iterdir() if p.name.startswith((TMP_PREFIX, f".{MANIFEST}", f".{SUMMARY}"))]
    for p in leftovers:
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
    return len(leftovers)


def _check_existing(out: Path, settings: dict[str, Any], overwrite: bool) -> None:
    if overwrite:
        _clear(out)
        return
    if not (out / MANIFEST).exists():
        foreign = [p.name for p in out.iterdir() if p.name not in (LOCK,) and not p.name.startswith(TMP_PREFIX)]
        if foreign:
            raise FileExistsError(f"{out} is not empty and has no {MANIFEST} (not a dataset made by collect.py; "
                                  f"found {sorted(foreign)[:5]}): choose another out=DIR or pass overwrite=true")
        return
    try:
        manifest = read_manifest(out, complete=False)
    except ManifestError as e:
        raise FileExistsError(f"{e}\nchoose another out=DIR or pass overwrite=true to replace it") from None
    if manifest["settings_hash"] != settings_hash(settings):
        diff = "\n  ".join(_settings_diff(manifest["settings"], settings))
        raise FileExistsError(
            f"{out} holds a dataset collected with other settings:\n  {diff}\n"
            f"to keep it, choose another out=DIR; to replace it, pass overwrite=true"
        )


def _existing_episodes(out: Path, commands: tuple[Command, ...]) -> dict[int, set[int]]:
    """Attempts already saved, per command index; every folder is validated."""
    wanted = {COMMANDS.index(c) for c in commands}
    done: dict[int, set[int]] = {ci: set() for ci in wanted}
    for p in sorted(out.glob("episode_*")):
        try:
            ci, attempt = job_of(p.name)
        except ValueError:
            raise EpisodeError(p, "unexpected folder name in a dataset; remove it") from None
        meta = validate_episode(p)  # complete folders are atomic; a bad one was damaged later
        if ci not in wanted or meta["command"] != COMMANDS[ci].sentence:
            raise EpisodeError(p, f"episode of {meta['command']!r} does not belong to this dataset's task")
        done[ci].add(attempt)
    return done


def _round(done: dict[int, set[int]], tried: dict[int, set[int]], n: int, cap: int) -> list[Job]:
    """The next attempts to run: per command, walking up from attempt 0, every untried attempt
    until saved + picked reaches n (so the n-th saved attempt has nothing untried below it).

    Jobs are interleaved across commands, so every command progresses together.
    """
    picks: list[tuple[int, Job]] = []
    for ci in sorted(done):
        k = a = 0
        mine: list[int] = []
        while k + len(mine) < n and a < cap:
            if a in done[ci]:
                k += 1
            elif a not in tried[ci]:
                mine.append(a)
            a += 1
        picks += [(i, (ci, a)) for i, a in enumerate(mine)]
    return [job for _, job in sorted(picks)]


def _chunks(jobs: list[Job], workers: int) -> list[list[Job]]:
    size = max(1, min(4, math.ceil(len(jobs) / (4 * workers))))  # small chunks: balanced tail, fine progress
    return [jobs[i:i + size] for i in range(0, len(jobs), size)]


def collect_dataset(out: Path | str, task: str, episodes_per_command: int, seed: int, workers: int,
                    sim: dict[str, Any], progress: bool = True, overwrite: bool = False,
                    max_attempts: int | None = None) -> dict[str, Any]:
    """Collect (or complete) the dataset ``out`` and return the summary written to ``out/collect_summary.json``.

    ``max_attempts`` per command defaults to ``2 * episodes_per_command + 10``: a
    command whose expert fails that often is reported short, not retried forever.
    """
    from tqdm import tqdm

    t_start = time.perf_counter()
    commands = commands_for_task(task)
    n = int(episodes_per_command)
    cap = min(SEEDS_PER_COMMAND, int(max_attempts) if max_attempts else 2 * n + 10)
    if not 1 <= n <= cap:
        raise ValueError(f"episodes_per_command={episodes_per_command!r}: use 1..{cap} (max_attempts={cap})")
    if int(workers) < 1:
        raise ValueError(f"workers={workers!r}: use 1 or more")
    sim = json.loads(json.dumps(sim))  # plain JSON types, as the manifest will hold them
    settings = {"format_version": FORMAT_VERSION, "task": task, "seed": int(seed), "sim": sim}
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)

    with open(out / LOCK, "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RuntimeError(f"another collection is writing {out} right now; wait for it or use another out=") from None
        _check_existing(out, settings, overwrite)
        leftovers = _remove_leftovers(out)
        done = _existing_episodes(out, commands)
        reused = {ci: len(a) for ci, a in done.items()}
        tried: dict[int, set[int]] = {ci: set() for ci in done}
        outcomes: dict[int, list[dict[str, Any]]] = {ci: [] for ci in done}

        jobs = _round(done, tried, n, cap)
        if jobs:
            write_json_atomic(out / MANIFEST, build_manifest(settings, commands, n))
        bar = tqdm(total=len(jobs), desc=f"collect {task}", unit="ep", disable=not progress, file=sys.stderr)
        pool = None
        if jobs and workers > 1:
            ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
            pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                       initargs=(sim, str(out), int(seed)))
        elif jobs:
            _init_worker(sim, str(out), int(seed))
        try:
            while jobs:
                for ci, a in jobs:
                    tried[ci].add(a)
                if pool is None:
                    for job in jobs:
                        _record(_run_chunk([job]), done, outcomes, bar)
                else:
                    futures = {pool.submit(_run_chunk, c) for c in _chunks(jobs, workers)}
                    while futures:
                        finished, futures = wait(futures, return_when=FIRST_COMPLETED)
                        for f in finished:
                            _record(f.result(), done, outcomes, bar)
                jobs = _round(done, tried, n, cap)
                bar.total += len(jobs)
                bar.refresh()
        finally:
            bar.close()
            if pool is not None:
                pool.shutdown(cancel_futures=True)
            _close_worker()

        # The dataset is the first n saved attempts per command (a larger earlier run left more on disk).
        episodes = {COMMANDS[ci].name: [name_of((ci, a)) for a in sorted(done[ci])[:n]] for ci in done}
        manifest = build_manifest(settings, commands, n, episodes)
        summary = _summary(out, task, n, seed, workers, commands, episodes, outcomes, reused, leftovers,
                           time.perf_counter() - t_start)
        changed = not (out / MANIFEST).exists() or json.loads((out / MANIFEST).read_text()) != manifest
        if changed or summary["attempted"]:  # a no-op rerun keeps the files (and the last real run's summary)
            write_json_atomic(out / MANIFEST, manifest)
            write_json_atomic(out / SUMMARY, summary)
    if progress:
        _print_summary(summary)
    return summary


def _record(results: list[dict[str, Any]], done: dict[int, set[int]], outcomes: dict[int, list[dict[str, Any]]],
            bar) -> None:
    for r in results:
        ci, attempt = r["job"]
        outcomes[ci].append(r)
        if r["success"]:
            done[ci].add(attempt)
        bar.update(1)


def _summary(out: Path, task: str, n: int, seed: int, workers: int, commands: tuple[Command, ...],
             episodes: dict[str, list[str]], outcomes: dict[int, list[dict[str, Any]]], reused: dict[int, int],
             leftovers: int, elapsed: float) -> dict[str, Any]:
    per_command = {}
    for c in commands:
        rs = outcomes[COMMANDS.index(c)]
        per_command[c.name] = {
            "attempted": len(rs),
            "succeeded": sum(r["success"] for r in rs),
            "saved": sum(r["success"] for r in rs),
            "reused": reused[COMMANDS.index(c)],
            "in_dataset": len(episodes[c.name]),
            "failures": dict(Counter(r["failure"] for r in rs if not r["success"])),
        }
    attempted = sum(v["attempted"] for v in per_command.values())
    steps = sum(r["steps"] for rs in outcomes.values() for r in rs)
    short = {k: v["in_dataset"] for k, v in per_command.items() if v["in_dataset"] < n}
    return {
        "out": str(out), "task": task, "episodes_per_command": n, "seed": int(seed), "workers": int(workers),
        "complete": not short, "short": short, "leftovers_removed": leftovers,
        "attempted": attempted, "saved": sum(v["saved"] for v in per_command.values()),
        "elapsed_s": round(elapsed, 3), "episodes_per_s": round(attempted / elapsed, 4) if attempted else None,
        "steps_per_s": round(steps / elapsed, 2) if attempted else None,
        "per_command": per_command,
    }


def _print_summary(s: dict[str, Any]) -> None:
    print(f"dataset {s['out']}: {s['episodes_per_command']} per command, {s['elapsed_s']:.1f} s, "
          f"{s['workers']} worker(s)")
    print(f"  {'command':<34} {'attempted':>9} {'succeeded':>9} {'saved':>6} {'reused':>6} {'total':>6}")
    for name, v in s["per_command"].items():
        print(f"  {name:<34} {v['attempted']:>9} {v['succeeded']:>9} {v['saved']:>6} {v['reused']:>6} "
              f"{v['in_dataset']:>6}" + (f"  failures {v['failures']}" if v["failures"] else ""))
    if s["short"]:
        print(f"  WARNING: fewer episodes than asked for {s['short']} (the expert failed too often; "
              f"see failures above)")
