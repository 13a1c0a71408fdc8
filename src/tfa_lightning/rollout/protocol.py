"""The evaluation protocols of the paper for one policy, written as results files.

Both ``eval.py`` and the final evaluation of ``train.py`` call :func:`run_protocols`:
the benign protocol and any disturbance protocols on the same seeded scenes,
videos of the first episodes, the "disappearing gorilla" figure for generator
models, and results.json / .md / .csv.

Each protocol's episode records are written (atomically) to
``out/protocols/<name>.json`` as soon as the protocol finishes, and results.json
last. A rerun into the same ``out`` with the same settings runs only the
protocols still missing (none once results.json is there); with other settings
it is refused before any work.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tfa_lightning.core.commands import Command, parse_command
from tfa_lightning.core.files import write_json_atomic
from tfa_lightning.core.video import write_video
from tfa_lightning.report import tables
from tfa_lightning.report.gorilla import closed_loop_summary, gorilla_figure
from tfa_lightning.rollout.evaluate import evaluate
from tfa_lightning.rollout.policies import policy_model
from tfa_lightning.sim.disturbances import Disturbances
from tfa_lightning.sim.env import TabletopEnv

PROTOCOLS = "protocols"  # out/protocols/<name>.json: one finished protocol (meta + episode records)


def _settings_diff(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    diff = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k, "<unset>"), new.get(k, "<unset>")
        if isinstance(a, dict) and isinstance(b, dict):
            diff += _settings_diff(a, b, f"{prefix}{k}.")
        elif a != b:
            diff.append(f"{prefix}{k}: {a!r} (in the folder) vs {b!r} (asked)")
    return diff


def finished_protocols(out: Path, meta: dict[str, Any], out_flag: str | None = "out") -> dict[str, list[dict]]:
    """Episode records of the protocols ``out`` already holds for these settings (``meta``).

    Raises FileExistsError, before any work, when ``out`` holds an evaluation with other settings.
    ``out_flag`` is how the calling command names the output folder (None: it has no such option).
    """
    elsewhere = f"choose another output folder ({out_flag}=DIR), " if out_flag else ""
    found: list[tuple[Path, dict[str, Any], dict[str, list[dict]]]] = []
    if (out / "results.json").exists():
        payload = tables.load_results(out / "results.json")
        found.append((out / "results.json", payload["meta"],
                      {k: v["episodes"] for k, v in payload["protocols"].items()}))
    else:
        for path in sorted((out / PROTOCOLS).glob("*.json")):
            saved = json.loads(path.read_text())
            found.append((path, saved["meta"], {path.stem: saved["episodes"]}))
    done: dict[str, list[dict]] = {}
    for path, old, records in found:
        if old != meta:
            diff = "\n  ".join(_settings_diff(old, meta))
            raise FileExistsError(f"results already exist: {path} comes from an evaluation with other settings:\n"
                                  f"  {diff}\n{elsewhere}rerun with its settings to complete it, or remove {out} "
                                  "first; nothing was overwritten")
        done.update(records)
    return done


def run_protocols(
    spec: dict[str, Any],
    meta: dict[str, Any],
    commands: Sequence[Command],
    sim: dict,
    protocols: dict[str, dict | None],
    out: Path,
    episodes: int,
    start_seed: int = 0,
    workers: int = 1,
    n_videos: int = 0,
    progress: bool = True,
    out_flag: str | None = "out",
    teacher: str | Path | None = None,
    seed_range: str = "test",
    factors: dict[str, list[str]] | None = None,
) -> dict[str, Any]:
    """Run every protocol (name -> disturbance config, None = benign) that ``out`` does not hold yet;
    returns the results payload (see the module docstring for reruns; ``out_flag``: finished_protocols).
    ``factors``: protocol name -> the held-out scene factors its scenes get (``sim.factors``, sim/factors.py)."""
    factors = {k: list(v) for k, v in (factors or {}).items()}
    unknown = sorted(set(factors) - set(protocols))
    if unknown:
        raise ValueError(f"factors name protocols {unknown} that are not run; protocols: {list(protocols)}")
    sims = {name: dict(sim, factors=[*sim.get("factors", []), *factors.get(name, [])]) if name in factors else sim
            for name in protocols}
    meta = json.loads(json.dumps(dict(meta, episodes_per_command=episodes, start_seed=start_seed,
                                      seed_range=seed_range, sim=sim,
                                      disturbances={k: v for k, v in protocols.items() if v is not None},
                                      **({"factors": factors} if factors else {}))))
    done = finished_protocols(out, meta, out_flag)  # before the work, not after
    if (out / "results.json").exists():
        return tables.load_results(out / "results.json")
    missing = {name: d for name, d in protocols.items() if name not in done}
    for name, disturbance in missing.items():  # every setting checked before the first episode
        TabletopEnv(sim=dict(sims[name]), disturbance=None).close()
        Disturbances.from_config(disturbance).check_tasks({c.task for c in commands})
    model = policy_model(spec)
    gorilla = bool(model and model["use_generator"])  # G gives x', m' for the gorilla figure
    for name, disturbance in missing.items():
        results = evaluate(
            spec, commands, episodes, start_seed=start_seed, sim=sims[name], disturbance=disturbance,
            workers=workers, keep_frames=n_videos, seed_range=seed_range,
            keep_reconstructions=n_videos if gorilla and disturbance is not None else 0, progress=progress,
        )
        records = [dict(r.record(), method=meta.get("method")) for r in results]
        kept = [r for r in results if r.frames is not None]
        for r in kept:
            write_video(r.frames, out / "videos" / f"{name}_{r.seed}.mp4")
        shown = [r for r in kept if r.reconstructions is not None]
        if shown:  # an episode in which the disturbance fired, when one did
            masked = closed_loop_masks(shown, teacher) if teacher is not None else {}
            r = next((r for r in shown if r.disturbances), shown[0])
            gorilla_figure(r, out / f"gorilla_{name}_{r.seed}.png", masked=masked.get(r.seed))
            if masked:
                write_json_atomic(out / f"reconstructions_{name}.json", closed_loop_summary(shown, masked))
        write_json_atomic(out / PROTOCOLS / f"{name}.json", {"meta": meta, "episodes": records})  # after its files
        done[name] = records
    payload = tables.results_payload({name: done[name] for name in protocols}, meta)
    tables.write_results(out, payload)
    return payload


def closed_loop_masks(shown: list, teacher: str | Path) -> dict[int, np.ndarray]:
    """The teacher's masked frames m (what it showed the policy) of each episode kept with x', m', by seed."""
    from tfa_lightning.lit.mask_cache import frame_masks, masked_frames
    from tfa_lightning.lit.teacher import load_teacher

    net = load_teacher(teacher)
    return {r.seed: masked_frames(r.frames, frame_masks(net, r.frames, parse_command(r.command))) for r in shown}


def overall_rate(payload: dict[str, Any], protocol: str = "benign") -> float:
    return float(payload["protocols"][protocol]["aggregate"]["overall"]["rate"])
