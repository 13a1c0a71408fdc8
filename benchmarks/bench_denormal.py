"""A trained policy's training step with denormal floats kept vs flushed to zero (``core.cpu``).

    python benchmarks/bench_denormal.py --ckpt outputs/push-tfa-cpu-seed0/checkpoints/epoch014.ckpt
    python benchmarks/bench_denormal.py --quick       # smoke run: fresh tiny weights, random windows

Like with like: both sides run the same module (the checkpoint's weights, restored before every
step so neither side trains it away from the other) on the same batches: D's loss forward and
backward, then G's (the two halves of ``LitPolicy.training_step``, without the optimiser
steps). Only ``torch.set_flush_denormal`` differs. Batches: ``--data DIR`` (a dataset with its
mask cache, real windows) or random windows of the checkpoint's shapes. Timed: the median step
of ``--steps`` after one untimed one; the ratio (kept / flushed) per round, rounds alternating
which side runs first; one thread (``--threads``). Fresh weights show no gap; a trained
checkpoint does (its weights and gradients reach float32's denormal range). Last line: JSON.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _bench import finish, machine, paired_rounds, ratio_line, spread

from tfa_lightning.lit.policy import LitPolicy


def _module(ckpt: str | None) -> LitPolicy:
    if ckpt:
        state = torch.load(ckpt, map_location="cpu", weights_only=False)
        module = LitPolicy(state["hyper_parameters"]["model"], state["hyper_parameters"]["data_info"])
        module.load_state_dict(state["state_dict"])
        return module
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=["scale=tiny"])
    info = {"vocab_size": 21, "n_objects": 8, "n_colours": 5, "image_size": int(cfg.scale.image_size),
            "joint_stats": {"mean": [0.0] * 8, "std": [1.0] * 8}}
    return LitPolicy(OmegaConf.to_container(cfg.model, resolve=True), info)


def _batches(module: LitPolicy, data: str | None, n: int, batch: int, window: int) -> list[dict[str, torch.Tensor]]:
    if data:
        from tfa_lightning.lit.datamodule import EpisodeDataModule

        masks = sorted(Path(data, "masks").glob("*"))
        dm = EpisodeDataModule(data, mode="windows", batch_size=batch, window=window, subsample=1,
                               mask_dir=str(masks[0]) if masks else None)
        dm.setup("fit")
        return [b for _, b in zip(range(n), dm.train_dataloader())]
    from tfa_lightning.core.commands import COMMANDS

    g = torch.Generator().manual_seed(0)
    size = int(module.hparams["data_info"]["image_size"])
    out = []
    for i in range(n):
        cs = [COMMANDS[6 + (i + j) % 4] for j in range(batch)]
        frames = torch.rand(batch, window, 3, size, size, generator=g) * 2 - 1
        out.append({"frames": frames, "masks": frames * (frames > 0.5),
                    "bow": torch.stack([torch.from_numpy(c.bag_of_words()) for c in cs]),
                    "tokens": torch.stack([torch.from_numpy(c.tokens()) for c in cs]),
                    "object": torch.tensor([c.object_id for c in cs]), "colour": torch.tensor([c.colour_id for c in cs]),
                    "states": torch.zeros(batch, window, 8), "targets": torch.randn(batch, window, 8, generator=g)})
    return out


def dg_step(module: LitPolicy, batch: dict[str, torch.Tensor]) -> None:
    """D's loss forward and backward, then G's: the two halves of ``LitPolicy.training_step``,
    without the optimiser steps."""
    inp = module.inputs(batch)
    fwd = module.visual_forward(inp)
    if module.discriminator is not None:
        module.zero_grad()
        module.discriminator_losses(inp, fwd)["d"].backward()
    module.zero_grad()
    module.generator_losses(inp, fwd)["g"].backward()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", help="a trained policy checkpoint (the case that matters)")
    parser.add_argument("--data", help="a dataset folder for real windows (default: random windows)")
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="smoke run: fresh tiny weights, 2 steps")
    args = parser.parse_args()
    before, started = machine(), time.perf_counter()
    torch.set_num_threads(args.threads)
    module = _module(None if args.quick else args.ckpt).train()
    weights = {k: v.clone() for k, v in module.state_dict().items()}
    steps = 2 if args.quick else args.steps
    batches = _batches(module, None if args.quick else args.data, steps + 1, 2 if args.quick else 16,
                       4 if args.quick else 16)

    def step(batch) -> float:
        module.load_state_dict(weights)
        t = time.perf_counter()
        dg_step(module, batch)
        return time.perf_counter() - t

    def side(flush: bool):
        def run() -> float:
            torch.set_flush_denormal(flush)
            step(batches[0])  # untimed
            return statistics.median(step(b) for b in batches[1:])
        return run

    times, orders = paired_rounds({"kept": side(False), "flushed": side(True)}, args.rounds,
                                  lambda r, name, v: f"{name}: {v * 1000:.0f} ms a step")
    ratio = spread([k / f for k, f in zip(times["kept"], times["flushed"])])
    print(ratio_line("step time, denormals kept / flushed", ratio))
    finish({"benchmark": "denormal", "ckpt": args.ckpt, "ratio": ratio, "order": orders,
            "kept_s": spread(times["kept"]), "flushed_s": spread(times["flushed"])}, before, started)


if __name__ == "__main__":
    main()
