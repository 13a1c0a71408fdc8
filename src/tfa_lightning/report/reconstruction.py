"""How well G rebuilt x and placed the target in m', epoch by epoch, for one or more runs:
``python -m tfa_lightning.report.reconstruction outputs/RUN [outputs/RUN2 ...]``.

The figures are the policy's validation metrics (``models.reconstruction_metrics``, logged by
``LitPolicy.validation_step`` on every validation epoch into ``csv/metrics.csv``): x' PSNR beside
a mean-frame baseline, and the distance between the centroids of m' and m beside a mean-spot
baseline (issue 13's goal: at most 2 px at 64 x 64). Read from the run folders: nothing is rerun.

``python -m tfa_lightning.report.reconstruction --ckpt CKPT [CKPT ...] --data DATA [--masks MASK_DIR]``
measures checkpoints afresh instead, on the validation windows of DATA (``lit.datamodule.policy_windows``):
the same figures with the metric of this version (runs logged before session 11 weighed the whole |m'|).
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Sequence
from pathlib import Path

COLUMNS = ("val/x_psnr", "val/x_psnr_mean_frame", "val/m_centroid_px", "val/m_centroid_px_mean", "val/where_px",
           "val/where_px_mean")
HEADERS = ("x' PSNR (dB)", "mean frame (dB)", "m' centroid (px)", "mean spot (px)", "L_where read-out (px)",
           "its mean spot (px)")  # the last two: policies with L_where only (E's side: does z say where?)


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


def checkpoint_metrics(ckpt: str | Path, data: str | Path, masks: str | Path | None = None,
                       batch_size: int = 16, subsample: int = 1) -> dict[str, float]:
    """COLUMNS of a policy checkpoint on ``data``'s validation windows (masks: its teacher's mask cache,
    for m' against m), as its validation step logs them: per-batch medians averaged over the batches."""
    import lightning.pytorch as pl

    from tfa_lightning.lit.datamodule import policy_windows
    from tfa_lightning.lit.policy import load_policy

    policy = load_policy(ckpt, flag="--ckpt")
    if policy.generator is None:
        raise ValueError(f"--ckpt {ckpt}: a policy without a generator ({policy.cfg['name']}) has no x' or m'")
    if policy.generator.masked and masks is None:
        raise ValueError(f"--ckpt {ckpt}: a policy with the masked branch needs --masks DATA/masks/<teacher key>, "
                         "the mask cache of its run's teacher (summary.json: mask_dir)")
    dm = policy_windows(dict(policy.hparams), data, masks, batch_size=batch_size, subsample=subsample)
    trainer = pl.Trainer(accelerator="cpu", logger=False, enable_progress_bar=False, enable_model_summary=False)
    got = trainer.validate(policy, dataloaders=dm.val_dataloader(), verbose=False)[0]
    return {c: float(got[c]) for c in COLUMNS if c in got}


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="G's reconstruction figures per validation epoch of train.py runs, "
                                                 "or of checkpoints measured afresh (--ckpt).")
    parser.add_argument("runs", nargs="*", help="train.py run folders (outputs/<name>)")
    parser.add_argument("--ckpt", nargs="+", default=[], help="policy checkpoints to measure on --data instead")
    parser.add_argument("--data", help="the dataset folder the checkpoints were trained on (with --ckpt)")
    parser.add_argument("--masks", help="its mask cache folder, DATA/masks/<teacher key> (with --ckpt)")
    parser.add_argument("--batch-size", type=int, default=16, help="validation batch size (scale=cpu: 16)")
    parser.add_argument("--subsample", type=int, default=1, help="frames subsampled as trained (scale=cpu: 1)")
    args = parser.parse_args(argv)
    if bool(args.runs) == bool(args.ckpt):
        parser.error("give run folders, or --ckpt CKPT ... --data DATA, not both")
    if args.ckpt:
        if not args.data:
            parser.error("--ckpt needs --data DATA (the dataset the checkpoints were trained on)")
        rows = {c: checkpoint_metrics(c, args.data, args.masks, args.batch_size, args.subsample)
                for c in args.ckpt}
        print("| checkpoint | " + " | ".join(HEADERS) + " |\n|---|" + "---|" * len(HEADERS))
        for c, r in rows.items():
            print(f"| {c} | " + " | ".join(f"{r[k]:.2f}" if k in r else "" for k in COLUMNS) + " |")
        print(json.dumps(rows))
        return
    print(markdown(args.runs), end="")
    print(json.dumps({str(r): run_metrics(r) for r in args.runs}))


if __name__ == "__main__":
    main()
