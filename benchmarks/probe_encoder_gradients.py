"""Which loss terms steer the policy's encoder, and how good its actions are against two baselines.

    python benchmarks/probe_encoder_gradients.py CKPT [--data data/push_cpu] [--mask-dir DIR] [--scale cpu]

Over a few training batches of the checkpoint's dataset: the mean norm of each L_G term's gradient on
the encoder's parameters alone (weighted as in training). On the validation split: the action
error (mean squared, joint units) of always predicting the mean target and of copying the
current joints, the figures the policy's ``val/action_mse`` is read against. The README's
L_GD finding came from this on a ``loss_weights.gd = 1`` checkpoint. The training windows are
built as train.py builds them at ``--scale`` (conf/data: batch size, window, subsample, window
stride; the target offset from the checkpoint's data_info). The last line is JSON.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _bench import finish, machine
from bench_train_step import train_config

from tfa_lightning.data.datasets import action_floors
from tfa_lightning.lit.datamodule import EpisodeDataModule, trained_targets
from tfa_lightning.rollout.policies import load_policy_checkpoint


def main() -> None:
    started, before = time.perf_counter(), machine()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ckpt")
    ap.add_argument("--data", default="data/push_cpu")
    ap.add_argument("--batches", type=int, default=8, help="training batches the gradient norms are averaged over")
    ap.add_argument("--mask-dir", default=None, help="the mask cache (default: the only one under DATA/masks)")
    ap.add_argument("--scale", default="cpu", help="conf/scale/* the checkpoint was trained at (its windows)")
    args = ap.parse_args()
    torch.manual_seed(0)
    module = load_policy_checkpoint(args.ckpt).train()  # the one safe reader; clear errors for a wrong file
    with tempfile.TemporaryDirectory() as tmp:
        data = train_config([f"scale={args.scale}"], tmp).data
    mask_dir = args.mask_dir
    if module.cfg["use_masks"] and mask_dir is None:
        caches = sorted((Path(args.data) / "masks").glob("*"))
        if len(caches) != 1:
            raise SystemExit(f"{args.data}/masks has {len(caches)} mask caches: pick one with --mask-dir")
        mask_dir = caches[0]
    dm = EpisodeDataModule(args.data, mode="windows", batch_size=int(data.batch_size), window=int(data.window),
                           subsample=int(data.subsample), mask_dir=mask_dir,
                           window_stride=data.window_stride, **trained_targets(module.hparams))
    dm.setup()

    encoder = list(module.encoder.parameters())
    norms: dict[str, list[float]] = {}
    for _, batch in zip(range(args.batches), dm.train_dataloader()):
        inp = module.inputs(batch)
        losses = module.generator_losses(inp, module.visual_forward(inp))
        for term in ("motor", "rec", "gd", "prior"):
            if term in losses:
                g = torch.autograd.grad(module.weights[term] * losses[term], encoder, retain_graph=True,
                                        allow_unused=True)
                norms.setdefault(term, []).append(float(torch.sqrt(sum((x ** 2).sum() for x in g if x is not None))))
    grads = {term: float(np.mean(v)) for term, v in norms.items()}
    for term, v in norms.items():
        print(f"L_{term:6s} gradient norm on E over {len(v)} batches: mean {np.mean(v):8.3f} "
              f"(min {min(v):.3f}, max {max(v):.3f})")

    copy_mse, mean_mse = action_floors(dm.val_set.store.episodes, dm.target_offset)
    print(f"val action error of the mean target: {mean_mse:.4f}; of copying the current joints: {copy_mse:.4f}")
    finish({"benchmark": "encoder_gradients", "ckpt": args.ckpt, "data": args.data, "scale": args.scale,
            "model": module.cfg["name"], "gd_weight": module.weights["gd"], "batches": len(next(iter(norms.values()))),
            "encoder_grad_norm": grads, "mean_action_mse": round(mean_mse, 4), "copy_state_mse": round(copy_mse, 4)},
           before, started, timed=False)


if __name__ == "__main__":
    main()
