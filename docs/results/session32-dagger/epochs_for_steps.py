"""python docs/results/session32-dagger/epochs_for_steps.py DEMOS DAGGER [--epochs 20]

The policy epochs that give a run on demonstrations + DAgger episodes the optimiser steps of a run on
the demonstrations alone for --epochs (scale=cpu, experiment=cpu: windows of 16 steps every 4, subsample 1,
target offset 5, batch 16): the
train windows of each, and the epoch count, rounded.
"""

import argparse
import math

from tfa_lightning.lit.datamodule import EpisodeDataModule


def train_batches(root: str, dagger: list[str], batch_size: int = 16) -> tuple[int, int]:
    dm = EpisodeDataModule(root, mode="windows", batch_size=batch_size, window=16, subsample=1, target_offset=5,
                           window_stride=4, dagger=dagger or None)
    dm.setup()
    return len(dm.train_set), math.ceil(len(dm.train_set) / batch_size)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("demos")
    ap.add_argument("dagger", nargs="+")
    ap.add_argument("--epochs", type=int, default=20)
    a = ap.parse_args()
    w0, b0 = train_batches(a.demos, [])
    w1, b1 = train_batches(a.demos, a.dagger)
    print(f"demonstrations: {w0} train windows, {b0} batches an epoch; {a.epochs} epochs = {a.epochs * b0} steps")
    print(f"+ DAgger: {w1} train windows ({w1 - w0} more), {b1} batches an epoch")
    e = round(a.epochs * b0 / b1)
    print(f"epochs for the same steps: {a.epochs * b0 / b1:.2f} -> {e} ({e * b1} steps, "
          f"{e * b1 / (a.epochs * b0):.3f}x)")


if __name__ == "__main__":
    main()
