"""python docs/results/session32-dagger/epochs_for_steps.py DEMOS DAGGER [--epochs 20] [OVERRIDE ...]

The policy epochs that give a run on demonstrations + DAgger episodes the optimiser steps of a run on
the demonstrations alone for --epochs: the train windows and batches an epoch of each, as train.py's
DataModule makes them (conf/train.yaml composed with task=push and the overrides given, e.g. scale=tiny),
and the epoch count, rounded.
"""

import argparse
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

CONF = Path(__file__).resolve().parents[3] / "conf"


def train_batches(data_cfg, root: str, dagger: list[str]) -> tuple[int, int]:
    dm = instantiate(data_cfg, root=root, mode="windows", dagger=dagger)
    dm.setup()
    return len(dm.train_set), len(dm.train_dataloader())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("demos")
    ap.add_argument("dagger")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["task=push", "data_root=/unused", *a.overrides])
    w0, b0 = train_batches(cfg.data, a.demos, [])
    w1, b1 = train_batches(cfg.data, a.demos, [a.dagger])
    print(f"demonstrations: {w0} train windows, {b0} batches an epoch; {a.epochs} epochs = {a.epochs * b0} steps")
    print(f"+ DAgger: {w1} train windows ({w1 - w0} more), {b1} batches an epoch")
    e = round(a.epochs * b0 / b1)
    print(f"epochs for the same steps: {a.epochs * b0 / b1:.2f} -> {e} ({e * b1} steps, "
          f"{e * b1 / (a.epochs * b0):.3f}x)")


if __name__ == "__main__":
    main()
