"""The validation action error of policy runs beside two floors on their data's validation split.

    python docs/results/session28-delta/action_error.py DATA RUN [RUN ...]

For each run (a train.py output folder with csv/metrics.csv and csv/hparams.yaml): val/action_mse (rad^2,
the mean over the 8 values of the joint target's squared error; the same quantity for absolute and delta
targets) at its first and last epoch and its lowest, beside two floors on DATA's validation episodes at the
run's target offset: copying the measured joints (a policy that stands still) and the mean target.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import yaml

from tfa_lightning.data.datasets import action_floors
from tfa_lightning.data.episode import read_episode


def val_episodes(root: Path) -> list:
    names = json.loads((root / "manifest.json").read_text())["split"]["val"]
    return [read_episode(root / n, images=False, segs=False) for n in sorted(names)]


def run_errors(run: Path) -> list[float]:
    if not (run / "csv" / "metrics.csv").is_file():
        raise SystemExit(f"{run}: no csv/metrics.csv (give train.py output folders)")
    rows = list(csv.DictReader((run / "csv" / "metrics.csv").open()))
    return [float(r["val/action_mse"]) for r in rows if r.get("val/action_mse")]


def main() -> None:
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    print(f"floors on {sys.argv[1]}'s val split at each run's target offset: copy = the measured joints, "
          "mean = the mean target")
    print(f"{'run':38s} {'targets':>8s} {'offset':>6s} {'epoch 0':>8s} {'last':>8s} {'lowest':>8s} {'copy':>7s} "
          f"{'mean':>7s} {'last / copy':>11s}")
    episodes = val_episodes(Path(sys.argv[1]))  # read once for all runs
    for run in map(Path, sys.argv[2:]):
        info = yaml.safe_load((run / "csv" / "hparams.yaml").read_text())["data_info"]
        offset, targets = int(info.get("target_offset", 1)), info.get("targets", "absolute")
        copy, mean = action_floors(episodes, offset)
        v = run_errors(run)
        print(f"{run.name:38s} {targets:>8s} {offset:6d} {v[0]:8.4f} {v[-1]:8.4f} {min(v):8.4f} {copy:7.4f} "
              f"{mean:7.4f} {v[-1] / copy:11.2f}")


if __name__ == "__main__":
    main()
