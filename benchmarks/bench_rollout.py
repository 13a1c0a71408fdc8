"""Rollout evaluation throughput with 1 and 2 worker processes, measured in the same run.

    python benchmarks/bench_rollout.py [--episodes 3] [--image-size 64] [--policy expert]

Both runs evaluate the same seeded episodes (results must agree); the time
includes spawning the workers and building their env and policy, as eval.py
pays it. Target: 2 workers at least 1.8x faster than 1 (needs 2 free cores).
Prints the figures, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import torch

from tfa_lightning.rollout.evaluate import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3, help="episodes per push command")
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--policy", default="expert", choices=["expert", "random"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    spec, sim = {"kind": args.policy}, {"image_size": args.image_size}
    seconds, records = {}, {}
    for workers in (1, 2):
        start = time.perf_counter()
        results = evaluate(spec, "push", args.episodes, sim=sim, workers=workers)
        seconds[workers] = time.perf_counter() - start
        records[workers] = [r.record() for r in results]
        steps = sum(r.steps for r in results)
        print(f"workers={workers}: {len(results)} episodes, {steps} steps in {seconds[workers]:.1f} s "
              f"({len(results) / seconds[workers]:.2f} episodes/s, {steps / seconds[workers]:.0f} steps/s)")
    if records[1] != records[2]:
        raise SystemExit("1 and 2 workers gave different episodes: evaluation is not deterministic")
    speedup = seconds[1] / seconds[2]
    print(f"speedup 2 vs 1 workers: {speedup:.2f}x (target >= 1.8x; {os.cpu_count()} CPUs visible)")
    print(json.dumps({
        "benchmark": "rollout_workers", "policy": args.policy, "image_size": args.image_size,
        "episodes": len(records[1]), "seconds_1_worker": round(seconds[1], 2), "seconds_2_workers": round(seconds[2], 2),
        "speedup": round(speedup, 3), "target": 1.8, "cpus": os.cpu_count(), "passed": speedup >= 1.8,
    }))


if __name__ == "__main__":
    main()
