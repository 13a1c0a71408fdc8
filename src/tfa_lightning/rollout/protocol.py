"""The evaluation protocols of the paper for one policy, written as results files.

Both ``eval.py`` and the final evaluation of ``train.py`` call :func:`run_protocols`:
the benign protocol and any disturbance protocols on the same seeded scenes,
videos of the first episodes, the "disappearing gorilla" figure for generator
models, and results.json / .md / .csv.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tfa_lightning.core.commands import Command
from tfa_lightning.core.video import write_video
from tfa_lightning.report import tables
from tfa_lightning.report.gorilla import gorilla_figure
from tfa_lightning.rollout.evaluate import evaluate

GENERATOR_MODELS = ("vae", "wo_tfa", "tfa")  # models whose generator gives x', m' (the gorilla figure)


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
    seed_range: str = "test",
) -> dict[str, Any]:
    """Run every protocol (name -> disturbance config, None = benign); returns the results payload."""
    tables.check_free(out)  # before the work, not after
    meta = dict(meta, episodes_per_command=episodes, start_seed=start_seed, seed_range=seed_range, sim=sim,
                disturbances={k: v for k, v in protocols.items() if v is not None})
    gorilla = spec["kind"] == "checkpoint" and meta.get("method") in GENERATOR_MODELS
    records = {}
    for name, disturbance in protocols.items():
        results = evaluate(
            spec, commands, episodes, start_seed=start_seed, sim=sim, disturbance=disturbance,
            workers=workers, keep_frames=n_videos, seed_range=seed_range,
            keep_reconstructions=n_videos if gorilla and disturbance is not None else 0, progress=progress,
        )
        records[name] = [dict(r.record(), method=meta.get("method")) for r in results]
        kept = [r for r in results if r.frames is not None]
        for r in kept:
            write_video(r.frames, out / "videos" / f"{name}_{r.seed}.mp4")
        shown = [r for r in kept if r.reconstructions is not None]
        if shown:  # an episode in which the disturbance fired, when one did
            r = next((r for r in shown if r.disturbances), shown[0])
            gorilla_figure(r, out / f"gorilla_{name}_{r.seed}.png")
    payload = tables.results_payload(records, meta)
    tables.write_results(out, payload)
    return payload


def overall_rate(payload: dict[str, Any], protocol: str = "benign") -> float:
    return float(payload["protocols"][protocol]["aggregate"]["overall"]["rate"])
