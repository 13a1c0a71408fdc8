"""How well G rebuilt x and placed the target in m', epoch by epoch, for one or more runs:
``python -m tfa_lightning.report.reconstruction outputs/RUN [outputs/RUN2 ...]``.

The figures are the policy's validation metrics (``models.reconstruction_metrics``, logged by
``LitPolicy.validation_step`` on every validation epoch into ``csv/metrics.csv``): x' PSNR beside
a mean-frame baseline, and the distance between the centroids of m' and m beside a mean-spot
baseline (issue 13's goal: at most 2 px at 64 x 64). Read from the run folders: nothing is rerun.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Sequence
from pathlib import Path

COLUMNS = ("val/x_psnr", "val/x_psnr_mean_frame", "val/m_centroid_px", "val/m_centroid_px_mean")
HEADERS = ("x' PSNR (dB)", "mean frame (dB)", "m' centroid (px)", "mean spot (px)")


def run_metrics(run: str | Path) -> list[dict[str, float]]:
    """One row per validation epoch of ``run`` (a train.py run folder): epoch and the COLUMNS it logged."""
    path = Path(run) / "csv" / "metrics.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: pass the folder of a train.py policy run "
                                "(outputs/<task>-<model>-<scale>-seed<seed>), whose csv logger writes it")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and not any(c in rows[0] for c in COLUMNS):
        raise ValueError(f"{path} logs none of {', '.join(COLUMNS)}: a run without a generator (model=just_encoder), "
                         "or one trained before these figures were logged (issue 13)")
    return [{"epoch": int(r["epoch"]), **{c: float(r[c]) for c in COLUMNS if r.get(c)}}
            for r in rows if r.get("val/x_psnr")]


def markdown(runs: Sequence[str | Path]) -> str:
    lines = ["| run | epoch | " + " | ".join(HEADERS) + " |", "|---|---|" + "---|" * len(HEADERS)]
    for run in runs:
        for r in run_metrics(run):
            cells = [f"{r[c]:.2f}" if c in r else "" for c in COLUMNS]
            lines.append(f"| {Path(run).name} | {r['epoch']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="G's reconstruction figures per validation epoch of train.py runs.")
    parser.add_argument("runs", nargs="+", help="train.py run folders (outputs/<name>)")
    args = parser.parse_args(argv)
    print(markdown(args.runs), end="")
    print(json.dumps({str(r): run_metrics(r) for r in args.runs}))


if __name__ == "__main__":
    main()
