"""Collection throughput: expert episodes per second with 1 and with 2 worker processes.

    python benchmarks/bench_collect.py              # the measurement (push, 6 per command, 4 rounds)
    python benchmarks/bench_collect.py --quick      # smoke run (1 per command, 2 rounds)

Like with like: every run collects the same fresh dataset (same task, seeds and sim
settings, so the same attempts and the same saved episodes, checked) into its own
temporary folder through ``collect_dataset``, as collect.py does; the time is the run's
``elapsed_s``, worker start-up included (collect.py pays it too). Each round runs both
worker counts, the order alternating (1 then 2, then 2 then 1); the speed-up (episodes/s
with 2 workers over 1) is taken per round; the median with min/max and IQR is reported.
Target (issue 2): >= 1.8x, which needs 2 free cores. Last line: JSON.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _bench import finish, machine, paired_rounds, ratio_line, spread
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.rollout.collect import collect_dataset

CONF = Path(__file__).resolve().parents[1] / "conf"


def sim_config(scale: str, task: str, overrides: list[str]) -> dict:
    """conf/collect.yaml's sim at ``scale``, as collect.py composes it."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("collect", overrides=[f"scale={scale}", f"task={task}", *[f"sim.{o}" for o in overrides]])
    return OmegaConf.to_container(cfg.sim, resolve=True)


def collect_once(tmp: Path, task: str, n: int, workers: int, sim: dict, run: list[int]) -> dict:
    run[0] += 1
    out = tmp / f"run{run[0]}_w{workers}"
    s = collect_dataset(out, task, n, 0, workers, sim, progress=False)
    return {"attempted": s["attempted"], "saved": s["saved"], "elapsed_s": s["elapsed_s"],
            "episodes_per_s": s["attempted"] / s["elapsed_s"], "steps_per_s": s["steps_per_s"],
            "episodes": sorted(p.name for p in out.glob("episode_*"))}


def main() -> None:
    started, before = time.perf_counter(), machine()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="push")
    ap.add_argument("--scale", default="cpu", help="conf/scale/*: the frames' size (sim.image_size)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a conf/sim override")
    ap.add_argument("--episodes-per-command", type=int, default=None, help="default 6; 1 with --quick")
    ap.add_argument("--rounds", type=int, default=None, help="paired rounds (default 4; 2 with --quick)")
    ap.add_argument("--quick", action="store_true", help="smoke run: 1 episode per command, 2 rounds")
    args = ap.parse_args()
    n = args.episodes_per_command or (1 if args.quick else 6)
    rounds = args.rounds or (2 if args.quick else 4)
    sim = sim_config(args.scale, args.task, args.set)
    run = [0]
    with tempfile.TemporaryDirectory() as tmp:
        sides = {w: (lambda w=w: collect_once(Path(tmp), args.task, n, w, sim, run)) for w in (1, 2)}
        runs, orders = paired_rounds(sides, rounds, lambda r, w, v: (
            f"{w} worker(s): {v['attempted']} episodes ({v['saved']} saved) in {v['elapsed_s']:.1f} s "
            f"= {v['episodes_per_s']:.3f} episodes/s, {v['steps_per_s']:.0f} steps/s"))
    every = runs[1] + runs[2]
    if any(r["episodes"] != every[0]["episodes"] or r["attempted"] != every[0]["attempted"] for r in every):
        raise SystemExit("runs collected different episodes: collection is not deterministic, the rates do not compare")
    speedups = spread([b["episodes_per_s"] / a["episodes_per_s"] for a, b in zip(runs[1], runs[2])])
    rate = {w: float(np.median([r["episodes_per_s"] for r in runs[w]])) for w in (1, 2)}
    print(f"task {args.task}, {n} per command, image {sim['image_size']}px: every run attempted the same "
          f"{every[0]['attempted']} episodes and saved the same {every[0]['saved']}")
    print(f"episodes/s (median of rounds): 1 worker {rate[1]:.3f}, 2 workers {rate[2]:.3f}")
    print(ratio_line("speed-up, 2 workers over 1", speedups, ">= 1.8x (needs 2 free cores)"))
    finish({
        "benchmark": "collect", "quick": args.quick, "task": args.task, "scale": args.scale, "sim_overrides": args.set,
        "image_size": sim["image_size"], "episodes_per_command": n, "attempted": every[0]["attempted"],
        "saved": every[0]["saved"], "rounds": rounds, "order": orders,
        "episodes_per_s_1_worker": round(rate[1], 4), "episodes_per_s_2_workers": round(rate[2], 4),
        "ratio": {"what": "episodes/s, 2 workers / 1 worker", **speedups}, "target": {"min": 1.8},
        "meets_target": speedups["median"] >= 1.8,
    }, before, started)  # fmt: skip


if __name__ == "__main__":
    main()
