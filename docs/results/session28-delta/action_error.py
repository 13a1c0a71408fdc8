"""The validation action error of policy runs beside two floors on their data's validation split.

    python docs/results/session28-delta/action_error.py DATA RUN [RUN ...]

For each run (a train.py output folder with csv/**/metrics.csv): val/action_mse (rad^2, the mean over
the 8 values of the joint target's squared error; the same quantity for absolute and delta targets) at
its first and last epoch and its lowest. The floors, on DATA's validation episodes with the target offset
5 (conf/experiment/cpu.yaml): copying the measured joints (a policy that stands still) and the mean target.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from tfa_lightning.data.datasets import target_steps
from tfa_lightning.data.episode import read_episode


def floors(root: Path, offset: int = 5) -> tuple[float, float]:
    names = json.loads((root / "manifest.json").read_text())["split"]["val"]
    eps = [read_episode(root / n, images=False, segs=False) for n in sorted(names)]
    a = np.concatenate([e.actions[target_steps(np.arange(e.length), e.length, offset)] for e in eps])
    s = np.concatenate([e.states for e in eps])
    return float(((a - s) ** 2).mean()), float(((a - a.mean(0)) ** 2).mean())


def run_errors(run: Path) -> list[float]:
    files = sorted(run.glob("csv/**/metrics.csv"))
    if not files:
        raise SystemExit(f"{run}: no csv/**/metrics.csv (give train.py output folders)")
    rows = list(csv.DictReader(files[-1].open()))
    return [float(r["val/action_mse"]) for r in rows if r.get("val/action_mse")]


def main() -> None:
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    copy, mean = floors(Path(sys.argv[1]))
    print(f"floors on {sys.argv[1]} (val split): copy the measured joints {copy:.4f}, the mean target {mean:.4f}")
    print(f"{'run':45s} {'epoch 0':>8s} {'last':>8s} {'lowest':>8s} {'last / copy':>11s}")
    for run in map(Path, sys.argv[2:]):
        v = run_errors(run)
        print(f"{run.name:45s} {v[0]:8.4f} {v[-1]:8.4f} {min(v):8.4f} {v[-1] / copy:11.2f}")


if __name__ == "__main__":
    main()
