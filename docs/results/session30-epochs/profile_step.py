"""Where one policy training step's time goes: the D and G halves (``bench_denormal.dg_step``), timed,
profiled by op (torch.profiler) and by module (forward hooks; the backward of each half).

    python docs/results/session30-epochs/profile_step.py CKPT DATA [--threads 2]

CKPT: a trained policy (its weights and config); DATA: its dataset with the mask cache. One-off readings,
no paired benchmark (``benchmarks/`` has those). Session 30 ran it alone, at 2 threads, on the session-29
main job's ``last.ckpt`` and data.
"""

import argparse
import collections
import sys
import time
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
from bench_denormal import _batches, _module, dg_step  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ckpt")
    ap.add_argument("data")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)  # as train.py (core.cpu)
    m = _module(args.ckpt).train()
    batches = _batches(m, args.data, 6, 16, 16)  # the cpu scale's batch 16, windows of 16
    dg_step(m, batches[0])  # untimed warm-up
    t = time.perf_counter()
    for b in batches[1:]:
        dg_step(m, b)
    print(f"step: {(time.perf_counter() - t) / 5:.3f} s a step, the mean of 5")
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for b in batches[1:4]:
            dg_step(m, b)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=12))
    spent: dict[str, float] = collections.defaultdict(float)
    for name in ("encoder", "generator", "discriminator", "motor"):
        mod = getattr(m, name)
        mod.register_forward_pre_hook(lambda mod, inp: setattr(mod, "_t0", time.perf_counter()))
        mod.register_forward_hook(lambda mod, inp, out, name=name: spent.__setitem__(
            f"{name} forward", spent[f"{name} forward"] + time.perf_counter() - mod._t0))
    for b in batches[1:4]:
        inp = m.inputs(b)
        fwd = m.visual_forward(inp)
        for half, losses in (("D", m.discriminator_losses), ("G", m.generator_losses)):
            m.zero_grad()
            loss = losses(inp, fwd)["d" if half == "D" else "g"]
            t = time.perf_counter()
            loss.backward()
            spent[f"{half} backward"] += time.perf_counter() - t
    print({k: round(v / 3, 4) for k, v in spent.items()}, "s per step")


if __name__ == "__main__":
    main()
