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

Every run first validates its settings (building one env: before anything is
written, so a failed start leaves nothing behind), then checks every episode
already on disk (cheaply: files, PNG headers and ends, array shapes; every
frame decoded with ``verify="full"``) and re-collects the damaged ones from
their own seeds, which gives them back byte for byte.
"""

from __future__ import annotations

import fcntl
import json
import multiprocessing as mp
import shutil
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import cv2

from tfa_lightning.core.commands import COMMANDS, Command, commands_for_task
from tfa_lightning.core.files import TMP_PREFIX, write_json_atomic
from tfa_lightning.core.pool import WorkerPool
from tfa_lightning.core.seeds import SEEDS_PER_COMMAND, train_seed
from tfa_lightning.data.episode import (
    FORMAT_VERSION,
    RECOLLECT,
    EpisodeError,
    episode_index,
    episode_name,
    validate_episode,
    write_episode,
)
from tfa_lightning.data.manifest import MANIFEST, ManifestError, build_manifest, read_manifest, settings_hash
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.dart import check_expert_noise
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import PICK_EXPERT_VERSION, ScriptedExpert

SUMMARY = "collect_summary.json"
# The attempts whose expert failed, kept with the settings' hash: a failed attempt leaves no episode, so
# without it every later check of the dataset (each train.py run) ran the failures below the N-th
# success again, to the same failure (a DART dataset at 2 cm: 22 of 262 attempts each time).
FAILED = "failed_attempts.json"
LOCK = ".collect.lock"

Job = tuple[int, int]  # (command index in COMMANDS, attempt)
VERIFY = ("quick", "full")  # how existing episodes are checked: files, headers and shapes | every frame decoded
# How collect.py spells the options its messages name; train.py passes its own (data_root=, data_overwrite=, ...).
COLLECT_PY = {"out": "out", "overwrite": "overwrite", "expert_noise": "expert_noise"}


def name_of(job: Job) -> str:
    return episode_name(job[0] * SEEDS_PER_COMMAND + job[1])


def job_of(name: str) -> Job:
    return divmod(episode_index(name), SEEDS_PER_COMMAND)


def describe(job: Job, base: int) -> str:
    ci, attempt = job
    return (f"{name_of(job)}: {COMMANDS[ci].sentence!r}, attempt {attempt}, "
            f"seed {train_seed(base, ci, attempt)}")


# ---------------------------------------------------------------- one worker (a process, or the caller when workers=1)

_WORKER: dict[str, Any] = {}


def _init_worker(sim: dict[str, Any], out: str, seed: int, noise: dict[str, float] | None = None) -> None:
    cv2.setNumThreads(1)  # one core per worker; W workers use W cores
    env = TabletopEnv(sim=sim, disturbance=None)
    _WORKER.update(env=env, expert=ScriptedExpert(env, noise=noise), out=Path(out), seed=seed)


def _close_worker() -> None:
    if "env" in _WORKER:
        _WORKER.pop("env").close()
    _WORKER.clear()


def scene_meta(env) -> dict[str, Any]:
    world = env.unwrapped.world
    return {"renderer": world.renderer, "distractors": [f"{d.colour} {d.name}" for d in world.distractors]}


def _run_job(job: Job) -> dict[str, Any]:
    """Run the expert on one attempt; save it if it succeeded; return its record."""
    env, expert, out, base = _WORKER["env"], _WORKER["expert"], _WORKER["out"], _WORKER["seed"]
    ci, attempt = job
    command = COMMANDS[ci]
    seed = train_seed(base, ci, attempt)
    t0 = time.perf_counter()
    result = run_episode(env, expert, command, seed, record=True)
    if result.success:
        meta = {"command": command.sentence, "task": command.task, "object": command.object,
                "colour": command.colour, "seed": seed, "command_index": ci, "attempt": attempt,
                "success": True, "expert": type(expert).__name__, **scene_meta(env)}
        if expert.noise is not None:
            meta["expert_noise"] = expert.noise.settings
        write_episode(out, name_of(job), result.frames, result.segs, result.states, result.actions, meta)
    return {"job": job, "success": result.success, "failure": result.failure, "steps": result.steps,
            "seconds": time.perf_counter() - t0}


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


def clear_dataset(out: Path, also: tuple[str, ...] = ()) -> None:
    """Remove what collect writes, and the files named in ``also`` (never anything else in ``out``)."""
    for p in out.iterdir():
        if p.name in (MANIFEST, SUMMARY, FAILED, "masks", *also) or p.name.startswith(("episode_", TMP_PREFIX, f".{MANIFEST}")):
            shutil.rmtree(p) if p.is_dir() else p.unlink()


def remove_leftovers(out: Path) -> int:
    """Temp folders/files of killed writers."""
    leftovers = [p for p in out.iterdir() if p.name.startswith((TMP_PREFIX, f".{MANIFEST}", f".{SUMMARY}", f".{FAILED}"))]
    for p in leftovers:
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
    return len(leftovers)


def check_existing(out: Path, settings: dict[str, Any], spelling: dict[str, str]) -> None:
    """Refuse a folder that is not a dataset of these settings (nothing is written before this passes)."""
    if not out.is_dir():
        return
    other, replace = f"{spelling['out']}=DIR", f"{spelling['overwrite']}=true"
    if not (out / MANIFEST).exists():
        foreign = [p.name for p in out.iterdir() if p.name not in (LOCK,) and not p.name.startswith(TMP_PREFIX)]
        if foreign:
            raise FileExistsError(f"{out} is not empty and has no {MANIFEST} (not a dataset made by collect.py; "
                                  f"found {sorted(foreign)[:5]}): choose another {other} or pass {replace}")
        return
    try:
        manifest = read_manifest(out, complete=False)
    except ManifestError as e:
        raise FileExistsError(f"{e}\nchoose another {other} or pass {replace} to replace it") from None
    if manifest["settings_hash"] != settings_hash(settings):
        diff = "\n  ".join(_settings_diff(manifest["settings"], settings))
        # DART became scale=cpu's default in session 29: a clean dataset of before is usable as it was collected
        had = manifest["settings"].get("expert_noise") or {"std": 0.0, "corr": settings.get("expert_noise", {}).get("corr", 0.9)}
        same_but_noise = {k: v for k, v in manifest["settings"].items() if k != "expert_noise"} == {
            k: v for k, v in settings.items() if k != "expert_noise"}
        flag = spelling.get("expert_noise", "expert_noise")
        miss = f" {flag}.miss={had.get('miss', 0.0)}" if "miss" in had or "miss" in settings.get("expert_noise", {}) else ""
        as_it_is = (f"; to use it as collected, pass {flag}.std={had['std']} {flag}.corr={had['corr']}{miss}"
                    if same_but_noise else "")
        raise FileExistsError(
            f"{out} holds a dataset collected with other settings:\n  {diff}\n"
            f"to keep it, choose another {other}; to replace it, pass {replace}{as_it_is}"
        )


def _existing_episodes(out: Path, commands: tuple[Command, ...], verify: str
                       ) -> tuple[dict[int, set[int]], dict[str, str]]:
    """Attempts already saved, per command index, and the damaged episodes (name -> problem): complete
    folders are atomic, so a bad one was damaged later, and its seed makes it again."""
    wanted = {COMMANDS.index(c) for c in commands}
    done: dict[int, set[int]] = {ci: set() for ci in wanted}
    damaged: dict[str, str] = {}
    for p in sorted(out.glob("episode_*")):
        try:
            ci, attempt = job_of(p.name)
        except ValueError:
            raise EpisodeError(p, "unexpected folder name in a dataset; remove it") from None
        if ci not in wanted:
            raise EpisodeError(p, f"an episode of {COMMANDS[ci].sentence!r}, which is not one of this dataset's "
                                  f"commands; remove it")
        try:
            meta = validate_episode(p, decode=verify == "full")
        except EpisodeError as e:
            damaged[p.name] = f"{e.path.relative_to(out)}: {e.problem.removesuffix(f': {RECOLLECT}')}"
            continue
        if meta["command"] != COMMANDS[ci].sentence:
            raise EpisodeError(p, f"episode of {meta['command']!r} in the folder of {COMMANDS[ci].sentence!r}; "
                                  f"remove it")
        done[ci].add(attempt)
    return done, damaged


def _known_failures(out: Path, settings: dict[str, Any], done: dict[int, set[int]]) -> dict[int, set[int]]:
    """The attempts an earlier run of these settings saw fail (none when its file is missing, unreadable
    or of other settings: they are then run again, which is only slower)."""
    known: dict[int, set[int]] = {ci: set() for ci in done}
    try:
        record = json.loads((out / FAILED).read_text())
        if record.get("settings_hash") != settings_hash(settings):
            return known
        for name, attempts in record["failed"].items():
            ci = next(i for i, c in enumerate(COMMANDS) if c.name == name)
            if ci in known:
                known[ci] = {int(a) for a in attempts} - done[ci]
    except (OSError, ValueError, KeyError, TypeError, AttributeError, StopIteration):
        return {ci: set() for ci in done}
    return known


def _check_settings(task: str, n: int, cap: int, seed: Any, workers: Any, verify: str,
                    sim: dict[str, Any]) -> tuple[tuple[Command, ...], int]:
    """Every setting checked, before anything is written: (commands, seed). Builds one env (the
    sim settings' own checks) and every seed the collection may use."""
    commands = commands_for_task(task)
    if not 1 <= n <= cap:
        raise ValueError(f"episodes_per_command={n!r}: use 1..{cap} (max_attempts={cap})")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers={workers!r}: use 1 or more")
    if verify not in VERIFY:
        raise ValueError(f"verify={verify!r}: use one of {VERIFY}")
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise ValueError(f"seed={seed!r}: use an integer") from None
    for c in commands:  # the first and the last attempt this collection may run
        train_seed(seed, COMMANDS.index(c), 0)
        train_seed(seed, COMMANDS.index(c), cap - 1)
    TabletopEnv(sim=sim, disturbance=None).close()
    return commands, seed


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


def collect_dataset(out: Path | str, task: str, episodes_per_command: int, seed: int, workers: int,
                    sim: dict[str, Any], progress: bool = True, overwrite: bool = False,
                    max_attempts: int | None = None, verify: str = "quick",
                    spelling: dict[str, str] | None = None, expert_noise: dict[str, Any] | None = None
                    ) -> dict[str, Any]:
    """Collect (or complete, or repair) the dataset ``out``; return the summary written to
    ``out/collect_summary.json``.

    ``max_attempts`` per command defaults to ``2 * episodes_per_command + 10``: a
    command whose expert fails that often is reported short, not retried forever.
    ``verify``: "quick" checks existing episodes' files, headers and shapes, "full" decodes
    every frame too. ``spelling``: how the caller's command names the ``out`` and ``overwrite``
    options in messages (collect.py's by default). ``expert_noise`` (``{"std", "corr"}``, std 0 = off):
    the expert's hand pushed off its plan while it acts and its clean targets recorded (``sim.dart``);
    a dataset records it in its settings, so clean and noisy demonstrations are never mixed.
    """
    from tqdm import tqdm

    t_start = time.perf_counter()
    spelling = {**COLLECT_PY, **(spelling or {})}
    n = int(episodes_per_command)
    cap = min(SEEDS_PER_COMMAND, int(max_attempts) if max_attempts else 2 * n + 10)
    sim = json.loads(json.dumps(sim))  # plain JSON types, as the manifest will hold them
    noise = check_expert_noise(expert_noise, flag=spelling.get("expert_noise", "expert_noise"))
    commands, seed = _check_settings(task, n, cap, seed, workers, verify, sim)
    settings = {"format_version": FORMAT_VERSION, "task": task, "seed": seed, "sim": sim}
    if noise is not None:  # a clean dataset keeps its settings (and hash)
        settings["expert_noise"] = noise
    if task != "push":  # push datasets keep their settings (and hash): their expert did not change
        settings["pick_expert"] = PICK_EXPERT_VERSION
    out = Path(out).resolve()
    if not overwrite:
        check_existing(out, settings, spelling)
    out.mkdir(parents=True, exist_ok=True)

    with open(out / LOCK, "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            # Another run (collect.py, or train.py's check of the same dataset) holds it: wait, then
            # check what it left; two runs started together then share one dataset.
            print(f"another collection is writing {out}; waiting for it to finish (or stop this and use "
                  f"another {spelling['out']}=DIR)", file=sys.stderr, flush=True)
            fcntl.flock(lock, fcntl.LOCK_EX)
        if overwrite:
            clear_dataset(out)
        else:
            check_existing(out, settings, spelling)  # again, under the lock
        leftovers = remove_leftovers(out)
        done, damaged = _existing_episodes(out, commands, verify)
        reused = {ci: len(a) for ci, a in done.items()}
        failed = _known_failures(out, settings, done)
        tried: dict[int, set[int]] = {ci: set(a) for ci, a in failed.items()}
        outcomes: dict[int, list[dict[str, Any]]] = {ci: [] for ci in done}

        jobs = _round(done, tried, n, cap)
        if jobs:
            write_json_atomic(out / MANIFEST, build_manifest(settings, commands, n))  # incomplete until the end
        for name in damaged:  # after the manifest says so: a kill now leaves a dataset readers refuse
            shutil.rmtree(out / name)
        bar = tqdm(total=len(jobs), desc=f"collect {task}", unit="ep", disable=not progress, file=sys.stderr)
        context = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        with WorkerPool(workers, init=_init_worker, initargs=(sim, str(out), seed, noise), close=_close_worker,
                        context=context) as pool:
            try:
                while jobs:
                    for ci, a in jobs:
                        tried[ci].add(a)
                    for _, record in pool.run(_run_job, jobs, describe=lambda job: describe(job, seed)):
                        _record(record, done, outcomes, bar)
                    jobs = _round(done, tried, n, cap)
                    bar.total += len(jobs)
                    bar.refresh()
            finally:
                bar.close()

        # The dataset is the first n saved attempts per command (a larger earlier run left more on disk).
        episodes = {COMMANDS[ci].name: [name_of((ci, a)) for a in sorted(done[ci])[:n]] for ci in done}
        manifest = build_manifest(settings, commands, n, episodes)
        summary = _summary(out, task, n, seed, workers, commands, episodes, outcomes, reused, leftovers,
                           time.perf_counter() - t_start)
        summary["damaged"] = damaged
        summary["known_failures_skipped"] = sum(len(a) for a in failed.values())
        changed = not (out / MANIFEST).exists() or json.loads((out / MANIFEST).read_text()) != manifest
        if changed or summary["attempted"]:  # a no-op rerun keeps the files (and the last real run's summary)
            for ci, rs in outcomes.items():
                failed[ci] |= {r["job"][1] for r in rs if not r["success"]}
            write_json_atomic(out / FAILED, {"settings_hash": settings_hash(settings), "failed": {
                COMMANDS[ci].name: sorted(a) for ci, a in sorted(failed.items())}})
            write_json_atomic(out / MANIFEST, manifest)
            write_json_atomic(out / SUMMARY, summary)
    if progress:
        _print_summary(summary)
    return summary


def _record(r: dict[str, Any], done: dict[int, set[int]], outcomes: dict[int, list[dict[str, Any]]], bar) -> None:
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
    if s.get("damaged"):
        print(f"  re-collected {len(s['damaged'])} damaged episode(s):")
        for name, problem in s["damaged"].items():
            print(f"    {name}: {problem}")
    if s["short"]:
        print(f"  WARNING: fewer episodes than asked for {s['short']} (the expert failed too often; "
              f"see failures above)")
