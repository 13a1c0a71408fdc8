"""Collection throughput: episodes per second with 1 and with 2 workers, same run, same settings.

    python benchmarks/bench_collect.py [--task push] [--episodes-per-command 6] [--image-size 64]

Each worker count collects the same fresh dataset (the same seeds, so the same
episodes) into its own temporary folder; wall time includes starting the
workers. Target (issue 2): 2 workers at least 1.8x one. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.rollout.collect import collect_dataset

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="push")
    parser.add_argument("--episodes-per-command", type=int, default=6)
    parser.add_argument("--image-size", type=int, default=64, help="the cpu scale's frames")
    args = parser.parse_args()
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name="collect", overrides=[f"task={args.task}", f"sim.image_size={args.image_size}"])
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            s = collect_dataset(Path(tmp) / f"w{workers}", args.task, args.episodes_per_command, 0, workers, sim,
                                progress=False)
            rates[workers] = s["attempted"] / s["elapsed_s"]
            print(f"{workers} worker(s): {s['attempted']} episodes ({s['saved']} saved) in {s['elapsed_s']:.1f} s "
                  f"= {rates[workers]:.3f} episodes/s, {s['steps_per_s']:.1f} steps/s")
    ratio = rates[2] / rates[1]
    load = os.getloadavg()[0]
    print(f"speed-up with 2 workers: {ratio:.2f}x (target >= 1.8x) on {os.cpu_count()} CPU cores, "
          f"load average {load:.1f}" + (" (busy machine: other processes share the cores)" if load > 1.5 else ""))
    print(json.dumps({"benchmark": "collect", "task": args.task, "episodes_per_command": args.episodes_per_command,
                      "image_size": args.image_size, "cpu_count": os.cpu_count(), "load_avg": round(load, 2),
                      "episodes_per_s_1_worker": round(rates[1], 4), "episodes_per_s_2_workers": round(rates[2], 4),
                      "speedup_2_vs_1": round(ratio, 3), "target": 1.8, "meets_target": ratio >= 1.8}))


if __name__ == "__main__":
    main()
