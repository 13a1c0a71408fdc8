"""LitPolicy's training step under a real lightning.Trainer vs a plain PyTorch loop, same run.

Both sides run the same module's pieces (inputs, visual_forward,
discriminator_losses, generator_losses) on the same synthetic batches: the
plain loop with torch optimizers, .backward() and the same per-part clipping, Lightning
through manual optimisation, its loop, hooks and self.log. The ratio is the
cost of Lightning per batch; the issue's target is <= 1.05. Rounds alternate
the order of the two sides so drift cancels. Times are CPU seconds of this
process (one torch thread), robust to neighbours on a shared machine; per side
the figure is the best round's per-batch time after warm-up batches (timeit's
rule), and the median of the per-round paired ratios is printed too.

    python benchmarks/bench_train_step.py [--model tfa] [--scale cpu] [--batch 4] [--window 4] \
        [--set visual_frames=2 --set res_blocks=0]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from pathlib import Path

import lightning.pytorch as pl
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torch.utils.data import DataLoader

from tfa_lightning.core.commands import COLOUR_CLASSES, COMMANDS, OBJECT_CLASSES, VOCAB
from tfa_lightning.lit.policy import LitPolicy

CONF = Path(__file__).resolve().parents[1] / "conf"


def model_config(name: str, scale: str, overrides: list[str]) -> dict:
    """conf/model/<name>.yaml resolved against conf/scale/<scale>.yaml, with ``model.KEY=VALUE`` overrides."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        model = compose(f"model/{name}", overrides=[f"model.{o}" for o in overrides])
    cfg = OmegaConf.merge({"scale": OmegaConf.load(CONF / "scale" / f"{scale}.yaml")}, model)
    return OmegaConf.to_container(cfg.model, resolve=True)


def synthetic_batches(n: int, b: int, t: int, size: int, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    """n distinct batches per the Batches contract (docs/ARCHITECTURE.md); content is irrelevant to timing."""
    g = torch.Generator().manual_seed(seed)
    cmds = [COMMANDS[6 + i % 4] for i in range(b)]
    return [
        {
            "frames": torch.rand(b, t, 3, size, size, generator=g) * 2 - 1,
            "masks": torch.rand(b, t, 3, size, size, generator=g) * 2 - 1,
            "bow": torch.stack([torch.from_numpy(c.bag_of_words()) for c in cmds]),
            "object": torch.tensor([c.object_id for c in cmds]),
            "colour": torch.tensor([c.colour_id for c in cmds]),
            "states": torch.randn(b, t, 8, generator=g),
            "targets": torch.randn(b, t, 8, generator=g),
        }
        for _ in range(n)
    ]


def data_info(size: int) -> dict:
    return {
        "vocab_size": len(VOCAB), "n_objects": len(OBJECT_CLASSES), "n_colours": len(COLOUR_CLASSES),
        "image_size": size, "joint_stats": {"mean": [0.0] * 8, "std": [1.0] * 8},
    }  # fmt: skip


def now() -> float:
    """CPU seconds of this process: on a shared machine, what the step costs, not what the neighbours do."""
    return time.process_time()


class _Clock(pl.Callback):
    def __init__(self, warmup: int) -> None:
        self.warmup, self.start, self.end = warmup, 0.0, 0.0

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if batch_idx == self.warmup:
            self.start = now()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self.end = now()


def run_lightning(cfg: dict, batches: list, warmup: int) -> float:
    torch.manual_seed(0)
    module = LitPolicy(cfg, data_info(cfg["image_size"]))
    clock = _Clock(warmup)
    trainer = pl.Trainer(
        accelerator="cpu", devices=1, max_epochs=1, logger=False, enable_checkpointing=False,
        enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0, callbacks=[clock],
        log_every_n_steps=10,  # as conf/trainer/cpu.yaml
    )  # fmt: skip
    trainer.fit(module, DataLoader(batches, batch_size=None))
    return (clock.end - clock.start) / (len(batches) - warmup)


def run_plain(cfg: dict, batches: list, warmup: int) -> float:
    torch.manual_seed(0)
    model = LitPolicy(cfg, data_info(cfg["image_size"])).train()
    opts = model.configure_optimizers()
    opts = opts[0] if isinstance(opts, tuple) else opts

    def update(opt: torch.optim.Optimizer, loss: torch.Tensor) -> None:
        opt.zero_grad()
        loss.backward()
        model.clip_parts(opt)  # the same per-part clipping as LitPolicy's step
        opt.step()

    start = 0.0
    for i, batch in enumerate(DataLoader(batches, batch_size=None)):
        if i == warmup:
            start = now()
        inp = model.inputs(batch)
        fwd = model.visual_forward(inp)
        if model.discriminator is not None:
            update(opts[0], model.discriminator_losses(inp, fwd)["d"])
        update(opts[-1], model.generator_losses(inp, fwd)["g"])
        model.batches_seen += 1
    return (now() - start) / (len(batches) - warmup)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default="tfa", choices=["tfa", "vae", "wo_tfa", "just_encoder"])
    p.add_argument("--scale", default="cpu")
    p.add_argument("--batch", type=int, default=4)
    p.add_argument("--window", type=int, default=4)
    p.add_argument("--steps", type=int, default=8, help="batches per run, warm-up included")
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="model config override")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    warnings.filterwarnings("ignore")
    cfg = model_config(args.model, args.scale, args.set)
    batches = synthetic_batches(4, args.batch, args.window, cfg["image_size"])
    batches = [batches[i % len(batches)] for i in range(args.steps)]
    times: dict[str, list[float]] = {"lightning": [], "plain": []}
    for r in range(args.rounds):
        for side in ("lightning", "plain") if r % 2 == 0 else ("plain", "lightning"):
            fn = run_lightning if side == "lightning" else run_plain
            times[side].append(fn(cfg, batches, args.warmup))
            print(f"round {r} {side:9s}: {1000 * times[side][-1]:8.1f} ms/batch (CPU)", flush=True)
    light, plain = min(times["lightning"]), min(times["plain"])
    ratio = light / plain
    paired = statistics.median(a / b for a, b in zip(times["lightning"], times["plain"]))
    print(
        f"model={args.model} scale={args.scale} {' '.join(args.set)} batch={args.batch}x{args.window} frames of "
        f"{cfg['image_size']}px, threads={args.threads}: lightning {1000 * light:.1f} ms, "
        f"plain {1000 * plain:.1f} ms per batch (best rounds), ratio {ratio:.3f}, "
        f"median paired ratio {paired:.3f} (target <= 1.05)"
    )
    print(json.dumps({
        "benchmark": "train_step", "model": args.model, "scale": args.scale, "batch": args.batch,
        "window": args.window, "overrides": args.set, "threads": args.threads, "rounds": args.rounds,
        "lightning_ms_per_batch": round(1000 * light, 2), "plain_ms_per_batch": round(1000 * plain, 2),
        "ratio": round(ratio, 4), "paired_ratio_median": round(paired, 4), "target": 1.05, "ok": ratio <= 1.05,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
