"""Rollout evaluation throughput: the same seeded episodes with 1 and with 2 worker processes.

    python benchmarks/bench_rollout.py              # the measurement (expert, 3 per push command, 4 rounds)
    python benchmarks/bench_rollout.py --quick      # smoke run (1 per command, 2 rounds)

Like with like: every run is one ``evaluate`` call (eval.py's and the final evaluation's
engine) on the same commands, evaluation seeds, policy and sim settings, so the same
episodes: their records must agree across all runs. The time includes spawning the
workers and building their env and policy, as eval.py pays it. Each round runs both
worker counts, the order alternating; the speed-up (seconds with 1 worker over seconds
with 2) is taken per round; the median with min/max and IQR is reported. Target: >= 1.8x,
which needs 2 free cores. Last line: JSON.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from _bench import finish, machine, paired_rounds, ratio_line, spread
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.rollout.evaluate import evaluate

CONF = Path(__file__).resolve().parents[1] / "conf"


def sim_config(scale: str, overrides: list[str]) -> dict:
    """conf/eval.yaml's sim at ``scale``, as eval.py composes it."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("eval", overrides=[f"scale={scale}", *[f"sim.{o}" for o in overrides]])
    return OmegaConf.to_container(cfg.sim, resolve=True)


def evaluate_once(spec: dict, task: str, episodes: int, sim: dict, workers: int) -> dict:
    start = time.perf_counter()
    results = evaluate(spec, task, episodes, sim=sim, workers=workers)
    seconds = time.perf_counter() - start
    return {"seconds": seconds, "episodes": len(results), "steps": sum(r.steps for r in results),
            "records": [r.record() for r in results]}


def main() -> None:
    started, before = time.perf_counter(), machine()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="push")
    ap.add_argument("--episodes", type=int, default=None, help="episodes per command (default 3; 1 with --quick)")
    ap.add_argument("--policy", default="expert", choices=["expert", "random"])
    ap.add_argument("--scale", default="cpu", help="conf/scale/*: the frames' size (sim.image_size)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a conf/sim override")
    ap.add_argument("--rounds", type=int, default=None, help="paired rounds (default 4; 2 with --quick)")
    ap.add_argument("--quick", action="store_true", help="smoke run: 1 episode per command, 2 rounds")
    args = ap.parse_args()
    episodes = args.episodes or (1 if args.quick else 3)
    rounds = args.rounds or (2 if args.quick else 4)
    torch.set_num_threads(1)  # as evaluate's workers: one thread each
    spec, sim = {"kind": args.policy}, sim_config(args.scale, args.set)
    sides = {w: (lambda w=w: evaluate_once(spec, args.task, episodes, sim, w)) for w in (1, 2)}
    runs, orders = paired_rounds(sides, rounds, lambda r, w, v: (
        f"{w} worker(s): {v['episodes']} episodes, {v['steps']} steps in {v['seconds']:.1f} s "
        f"({v['episodes'] / v['seconds']:.2f} episodes/s, {v['steps'] / v['seconds']:.0f} steps/s)"))
    every = runs[1] + runs[2]
    if any(r["records"] != every[0]["records"] for r in every):
        raise SystemExit("runs gave different episodes: evaluation is not deterministic, the times do not compare")
    speedups = spread([a["seconds"] / b["seconds"] for a, b in zip(runs[1], runs[2])])
    seconds = {w: float(np.median([r["seconds"] for r in runs[w]])) for w in (1, 2)}
    success = sum(r["success"] for r in every[0]["records"])
    print(f"{args.policy} policy, task {args.task}, {episodes} per command, image {sim['image_size']}px: every run "
          f"gave the same {every[0]['episodes']} episodes ({every[0]['steps']} steps, {success} successes)")
    print(f"seconds (median of rounds): 1 worker {seconds[1]:.1f}, 2 workers {seconds[2]:.1f}")
    print(ratio_line("speed-up, 2 workers over 1", speedups, ">= 1.8x (needs 2 free cores)"))
    finish({
        "benchmark": "rollout", "quick": args.quick, "policy": args.policy, "task": args.task, "scale": args.scale,
        "sim_overrides": args.set, "image_size": sim["image_size"], "episodes": every[0]["episodes"],
        "steps": every[0]["steps"], "rounds": rounds, "order": orders,
        "seconds_1_worker": round(seconds[1], 2), "seconds_2_workers": round(seconds[2], 2),
        "ratio": {"what": "seconds, 1 worker / 2 workers", **speedups}, "target": {"min": 1.8},
        "meets_target": speedups["median"] >= 1.8,
    }, before, started)  # fmt: skip


if __name__ == "__main__":
    main()
