"""DataModule throughput (policy windows per second, 0 and 1 loader workers) against what the
policy's training step consumes, measured in the same rounds.

    python benchmarks/bench_datamodule.py                 # the measurement (scale=cpu, model=tfa)
    python benchmarks/bench_datamodule.py --quick         # smoke run
    python benchmarks/bench_datamodule.py --root DATASET  # an existing dataset instead of a fresh one

Without --root it collects a small push dataset (``--episodes-per-command`` expert episodes
per command, the scale's frames) with ``collect_dataset``. Windows carry teacher masks (a
synthetic mask cache in the teacher's format: loading cost does not depend on the values),
as the TFA policy reads them. Like with like: the loader is built with conf/data's settings
(batch size, window, subsample, target offset, window stride) as train.py builds it, and
the consumption is batch_size / the training step's time under the configured Trainer
(bench_train_step.py's Lightning side: CSV logger, default callbacks minus rollout) on
batches from that same loader. Loader: windows/s over its second epoch (workers started).
Each round measures the three sides, the order reversed every other round; the ratio
(loader / consumption) is taken per round; the median with min/max and IQR is reported.
Target (issue 3): the loader at least 5x what the step consumes. Last line: JSON.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from _bench import finish, machine, paired_rounds, ratio_line, spread
from bench_train_step import run_lightning, train_config
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.data.episode import read_episode
from tfa_lightning.data.manifest import read_manifest
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.rollout.collect import collect_dataset

CONF = Path(__file__).resolve().parents[1] / "conf"


def make_dataset(root: Path, scale: str, episodes_per_command: int) -> Path:
    """Expert push episodes at ``scale``'s frames, collected as collect.py does (2 workers)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        sim = OmegaConf.to_container(compose("collect", [f"scale={scale}"]).sim, resolve=True)
    collect_dataset(root, "push", episodes_per_command, 0, 2, sim, progress=False)
    return root


def make_masks(root: Path, masks: Path) -> Path:
    """A mask cache like the teacher's (uint8 [T, H, W] per episode); the values do not change loading cost."""
    masks.mkdir(parents=True)
    split = read_manifest(root)["split"]
    for name in split["train"] + split["val"]:
        e = read_episode(root / name, images=False)
        h, w = e.meta["image_size"]
        np.save(masks / f"{name}.npy", np.full((e.length, h, w), 128, np.uint8))
    return masks


def datamodule(cfg, root: Path, masks: Path, workers: int, in_memory: bool = False) -> EpisodeDataModule:
    """The windows DataModule with conf/data's settings (train.py's), ``workers`` loader processes."""
    d = cfg.data
    dm = EpisodeDataModule(root, mode="windows", batch_size=int(d.batch_size), window=int(d.window),
                           subsample=int(d.subsample), num_workers=workers, pin_memory=bool(d.pin_memory),
                           in_memory=in_memory, mask_dir=masks, target_offset=int(d.target_offset),
                           window_stride=d.window_stride, targets=str(d.targets))
    dm.setup("fit")
    return dm


def loader_rate(cfg, root: Path, masks: Path, workers: int) -> dict:
    """Windows per second of the train loader over its second epoch (workers already started)."""
    loader = datamodule(cfg, root, masks, workers).train_dataloader()
    for _epoch in range(2):
        n, t0 = 0, time.perf_counter()
        for batch in loader:
            n += len(batch["frames"])
        elapsed = time.perf_counter() - t0
    return {"windows": n, "seconds": elapsed, "rate": n / elapsed}


def main() -> None:
    started, before = time.perf_counter(), machine()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", type=Path, default=None, help="an existing push dataset (default: collect one)")
    ap.add_argument("--scale", default=None, help="conf/scale/* (default: cpu; tiny with --quick)")
    ap.add_argument("--episodes-per-command", type=int, default=None, help="collected (default 3; 1 with --quick)")
    ap.add_argument("--steps", type=int, default=None, help="timed training steps per round (default 10; 3 with --quick)")
    ap.add_argument("--rounds", type=int, default=None, help="paired rounds (default 4; 2 with --quick)")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: the config's; 1 with --quick)")
    ap.add_argument("--quick", action="store_true", help="smoke run: scale=tiny, 1 episode per command, 2 rounds")
    args = ap.parse_args()
    q = args.quick
    scale = args.scale or ("tiny" if q else "cpu")
    n = args.episodes_per_command or (1 if q else 3)
    steps, warmup, rounds = args.steps or (3 if q else 10), 2, args.rounds or (2 if q else 4)
    overrides = ["model=tfa", f"scale={scale}"]
    warnings.filterwarnings("ignore")
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = train_config(overrides, tmp)
        torch.set_num_threads(args.threads or (1 if q else int(cfg.torch_threads)))
        root = args.root or make_dataset(Path(tmp) / "push", scale, n)
        masks = make_masks(root, Path(tmp) / "masks")  # never written into a given --root
        train_batches = list(datamodule(cfg, root, masks, 0, in_memory=True).train_dataloader())
        batches = [train_batches[i % len(train_batches)] for i in range(warmup + steps)]
        bs = len(batches[0]["frames"])

        def policy() -> dict:
            run = run_lightning(overrides, batches, warmup)
            return {"seconds": run["per_batch"], "rate": bs / run["per_batch"]}

        sides = {"loader_0": lambda: loader_rate(cfg, root, masks, 0),
                 "loader_1": lambda: loader_rate(cfg, root, masks, 1), "policy": policy}
        runs, orders = paired_rounds(sides, rounds, lambda r, name, v: (
            f"{name:8s}: {v['rate']:7.1f} windows/s" + (f" ({v['windows']} windows in {v['seconds']:.2f} s)"
                                                         if "windows" in v else f" ({v['seconds']:.3f} s per batch)")))
    ratios = {w: spread([a["rate"] / b["rate"] for a, b in zip(runs[f"loader_{w}"], runs["policy"])]) for w in (0, 1)}
    rate = {k: float(np.median([r["rate"] for r in v])) for k, v in runs.items()}
    d = cfg.data
    print(f"scale={scale}, model=tfa: batches of {bs} windows x {d.window} frames (subsample {d.subsample}, target "
          f"offset {d.target_offset}, stride {d.window_stride}), with masks; {len(train_batches)} train batches; "
          f"torch threads {torch.get_num_threads()}")
    print(f"windows/s (median of rounds): loader {rate['loader_0']:.1f} (0 workers), {rate['loader_1']:.1f} "
          f"(1 worker); the training step consumes {rate['policy']:.1f}")
    for w in (0, 1):
        print(ratio_line(f"loader ({w} worker{'' if w == 1 else 's'}) / consumption", ratios[w], ">= 5x"))
    best = max(ratios[0]["median"], ratios[1]["median"])
    finish({
        "benchmark": "datamodule", "quick": q, "scale": scale, "model": "tfa", "root": str(args.root) if args.root else None,
        "batch_size": bs, "window": int(d.window), "subsample": int(d.subsample), "target_offset": int(d.target_offset),
        "window_stride": d.window_stride, "train_batches": len(train_batches), "threads": torch.get_num_threads(),
        "steps": steps, "rounds": rounds, "order": orders,
        "windows_per_s_0_workers": round(rate["loader_0"], 1), "windows_per_s_1_worker": round(rate["loader_1"], 1),
        "policy_windows_per_s": round(rate["policy"], 2),
        "ratio": {"what": "loader (0 workers) / training-step consumption", **ratios[0]},
        "ratio_1_worker": {"what": "loader (1 worker) / training-step consumption", **ratios[1]},
        "target": {"min": 5.0}, "meets_target": best >= 5.0,
    }, before, started)  # fmt: skip


if __name__ == "__main__":
    main()
