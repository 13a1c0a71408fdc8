"""Where a trained teacher's detector puts the follow term's target map, per command (val/detector_on_target),
on a dataset's validation episodes: for teachers trained before the metric was logged.

    python docs/results/session22-teacher/detector_on_target.py CKPT [CKPT ...] DATA [--subsample 5]
"""

from __future__ import annotations

import argparse
import tempfile

import lightning.pytorch as L

from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", help="teacher checkpoints, then the dataset folder")
    ap.add_argument("--subsample", type=int, default=5, help="every n-th frame (task=all's teacher: 5)")
    args = ap.parse_args()
    *ckpts, data = args.paths
    dm = EpisodeDataModule(data, mode="frames", batch_size=32, subsample=args.subsample)
    dm.setup()
    for ckpt in ckpts:
        teacher = load_teacher(ckpt)
        with tempfile.TemporaryDirectory() as tmp:  # validation draws its figure into the trainer's folder
            trainer = L.Trainer(accelerator="cpu", logger=False, enable_progress_bar=False, enable_model_summary=False,
                                default_root_dir=tmp)
            m = trainer.validate(teacher, datamodule=dm, verbose=False)[0]
        det = {k.split("/")[-1]: float(v) for k, v in m.items() if k.startswith("val/detector_on_target/")}
        print(f"{ckpt}: detector on target mean {float(m['val/detector_on_target']):.3f}; p on target mean "
              f"{float(m['val/attention_on_target']):.3f}, min {float(m['val/attention_on_target_min']):.3f}")
        print("  " + " ".join(f"{k}={v:.3f}" for k, v in sorted(det.items())))


if __name__ == "__main__":
    main()
