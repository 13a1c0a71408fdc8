"""The policy's training step with its conv nets in channels-last (NHWC) vs the default (NCHW) memory.

    python benchmarks/bench_memory_format.py --ckpt CKPT --data DATA   # a trained TFA policy, real windows
    python benchmarks/bench_memory_format.py --quick                   # smoke run: fresh tiny weights

Like with like: one module (the checkpoint's weights, restored before every step), the same batches,
the same thread count; only the memory format of the module's weights differs (``module.to(
memory_format=...)``; activations follow the weights' format through oneDNN's convolutions). Timed:
D's loss forward and backward, then G's (``bench_denormal.dg_step``, the two halves of
``LitPolicy.training_step`` without the optimiser steps), median over ``--steps`` steps after an
untimed one, per round; rounds alternate which side runs first. Checked: both sides give the same
losses (to float32 rounding), else the script stops. Ratio: channels-last / default (< 1: faster).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from _bench import finish, machine, paired_rounds, ratio_line, spread
from bench_denormal import _batches, _module, dg_step


def losses(module, batch) -> tuple[float, float]:
    """D's and G's total loss on ``batch`` (the values dg_step differentiates), no gradients kept."""
    with torch.no_grad():
        inp = module.inputs(batch)
        fwd = module.visual_forward(inp)
        d = float(module.discriminator_losses(inp, fwd)["d"]) if module.discriminator is not None else 0.0
        return d, float(module.generator_losses(inp, fwd)["g"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", help="a trained policy checkpoint")
    parser.add_argument("--data", help="its dataset folder (real windows; default: random windows)")
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--threads", type=int, default=2, help="torch threads (train.py: 2 on this machine)")
    parser.add_argument("--quick", action="store_true", help="smoke run: fresh tiny weights, 2 steps, 2 rounds")
    args = parser.parse_args()
    before, started = machine(), time.perf_counter()
    torch.set_num_threads(1 if args.quick else args.threads)
    module = _module(None if args.quick else args.ckpt).train()
    weights = {k: v.clone() for k, v in module.state_dict().items()}
    steps, rounds = (2, 2) if args.quick else (args.steps, args.rounds)
    batches = _batches(module, None if args.quick else args.data, steps + 1, 2 if args.quick else 16,
                       4 if args.quick else 16)
    formats = {"default": torch.contiguous_format, "channels_last": torch.channels_last}

    seen: dict[str, tuple[float, float]] = {}
    for name, fmt in formats.items():
        module.to(memory_format=fmt)
        module.load_state_dict(weights)
        torch.manual_seed(0)  # the same reparameterisation noise on both sides
        seen[name] = losses(module, batches[0])
    a, b = seen["default"], seen["channels_last"]
    if any(abs(x - y) > 1e-4 * max(1.0, abs(x)) for x, y in zip(a, b)):
        raise SystemExit(f"the sides differ: D, G losses {a} (default) vs {b} (channels_last)")
    print(f"same losses on both sides: D {a[0]:.5f} / {b[0]:.5f}, G {a[1]:.5f} / {b[1]:.5f}")

    def side(fmt: torch.memory_format):
        def step(batch) -> float:
            module.load_state_dict(weights)
            t = time.perf_counter()
            dg_step(module, batch)
            return time.perf_counter() - t

        def run() -> float:
            module.to(memory_format=fmt)
            step(batches[0])  # untimed
            return statistics.median(step(b) for b in batches[1:])
        return run

    times, orders = paired_rounds({n: side(f) for n, f in formats.items()}, rounds,
                                  lambda r, name, v: f"{name}: {v * 1000:.0f} ms a step")
    ratio = spread([c / d for c, d in zip(times["channels_last"], times["default"])])
    print(ratio_line("step time, channels_last / default", ratio))
    finish({"benchmark": "memory_format", "ckpt": args.ckpt, "threads": torch.get_num_threads(), "losses": seen,
            "ratio": ratio,
            "order": orders, "default_s": spread(times["default"]),
            "channels_last_s": spread(times["channels_last"])}, before, started)


if __name__ == "__main__":
    main()
