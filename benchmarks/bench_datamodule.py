"""DataModule throughput (policy windows per second, 0 and 1 loader workers) against what the
policy's training step consumes, on the same machine in the same run.

    python benchmarks/bench_datamodule.py [--root DATASET] [--batches 3]

Without --root it collects one expert episode per push command at the cpu
scale (64 x 64) and replicates them into a 48-episode dataset (loading cost does
not depend on the content). Windows carry teacher masks (a synthetic mask
cache), as the TFA policy reads them. The policy's consumption is
batch_size / (time of LitPolicy's training step: forward, both optimizer steps)
from a Lightning fit on the same batches; if lit/policy.py does not import,
only the loader is measured and the JSON says so. Target (issue 3): the loader
at least 5x faster than the training step consumes. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.core.commands import commands_for_task
from tfa_lightning.data.episode import episode_index, episode_name, read_episode
from tfa_lightning.data.manifest import MANIFEST, build_manifest, read_manifest, write_json_atomic
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.rollout.collect import collect_dataset

REPO = Path(__file__).resolve().parents[1]


def _compose(name: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose(config_name=name, overrides=overrides)


def make_dataset(root: Path, image_size: int, replicas: int) -> Path:
    """One real episode per push command, each copied ``replicas`` times under new names."""
    sim = OmegaConf.to_container(_compose("collect", [f"sim.image_size={image_size}"]).sim, resolve=True)
    src = root / "src"
    collect_dataset(src, "push", 1, 0, 1, sim, progress=False)
    out = root / "push"
    out.mkdir()
    episodes: dict[str, list[str]] = {}
    for path in sorted(src.glob("episode_*")):
        e = read_episode(path, images=False)
        for k in range(replicas):
            name = episode_name(episode_index(path.name) + k)
            shutil.copytree(path, out / name)
            episodes.setdefault(e.command.name, []).append(name)
    settings = read_manifest(src)["settings"]
    write_json_atomic(out / MANIFEST, build_manifest(settings, commands_for_task("push"), replicas, episodes))
    return out


def make_masks(root: Path, masks: Path) -> Path:
    """A mask cache like the teacher's (uint8 [T, H, W]); the values do not change loading cost."""
    masks.mkdir(parents=True)
    manifest = read_manifest(root)
    for name in manifest["split"]["train"] + manifest["split"]["val"]:
        e = read_episode(root / name, images=False)
        h, w = e.meta["image_size"]
        np.save(masks / f"{name}.npy", np.full((e.length, h, w), 128, np.uint8))
    return masks


def loader_rate(root: Path, masks: Path, workers: int, args) -> float:
    """Windows per second of the train loader in a steady epoch (the second: workers already started)."""
    dm = EpisodeDataModule(root, mode="windows", batch_size=args.batch_size, window=args.window,
                           subsample=args.subsample, num_workers=workers, mask_dir=masks)
    dm.setup()
    loader = dm.train_dataloader()
    for _epoch in range(2):
        n, t0 = 0, time.perf_counter()
        for batch in loader:
            n += len(batch["frames"])
        elapsed = time.perf_counter() - t0
    print(f"loader, {workers} worker(s): {n} windows of {args.window} frames in {elapsed:.2f} s "
          f"= {n / elapsed:.1f} windows/s")
    return n / elapsed


def policy_rate(root: Path, masks: Path, args) -> tuple[float, str]:
    """Windows per second the TFA policy's training step consumes (median over ``args.batches`` steps)."""
    import lightning as L

    from tfa_lightning.lit.policy import LitPolicy

    cfg = _compose("train", [f"scale={args.scale}", "model=tfa"])
    model = OmegaConf.to_container(cfg.model, resolve=True)
    dm = EpisodeDataModule(root, mode="windows", batch_size=args.batch_size, window=args.window,
                           subsample=args.subsample, mask_dir=masks, in_memory=True)
    dm.setup()
    times: list[float] = []

    class Timer(L.Callback):
        def on_train_batch_start(self, *a) -> None:
            self.t0 = time.perf_counter()

        def on_train_batch_end(self, *a) -> None:
            times.append(time.perf_counter() - self.t0)

    trainer = L.Trainer(accelerator="cpu", devices=1, max_epochs=1, limit_train_batches=args.batches + 1,
                        limit_val_batches=0, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[Timer()])
    trainer.fit(LitPolicy(model, dm.data_info), train_dataloaders=dm.train_dataloader())
    step = statistics.median(times[1:])  # the first step warms up allocators
    print(f"policy (model=tfa, scale={args.scale}): training step {step:.3f} s per batch of {args.batch_size} "
          f"= {args.batch_size / step:.1f} windows/s")
    return args.batch_size / step, f"model=tfa scale={args.scale}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--root", type=Path, default=None, help="an existing dataset (default: make one)")
    parser.add_argument("--scale", default="cpu", help="conf/scale/*: window, subsample, batch size, image size")
    parser.add_argument("--replicas", type=int, default=12)
    parser.add_argument("--batches", type=int, default=1, help="timed policy training steps")
    args = parser.parse_args()
    scale = OmegaConf.load(REPO / "conf" / "scale" / f"{args.scale}.yaml")
    args.batch_size, args.window, args.subsample = int(scale.batch_size), int(scale.window), int(scale.subsample)
    torch.set_num_threads(int(os.environ.get("TFA_TORCH_THREADS", 2)))
    with tempfile.TemporaryDirectory() as tmp:
        root = args.root or make_dataset(Path(tmp), int(scale.image_size), args.replicas)
        masks = make_masks(root, Path(tmp) / "masks")  # never written into a given --root
        loader = {w: loader_rate(root, masks, w, args) for w in (0, 1)}
        try:
            consumed, what = policy_rate(root, masks, args)
        except Exception:  # another engineer's module: report the loader alone, and why
            traceback.print_exc()
            consumed, what = None, "lit/policy.py not usable: loader throughput only"
            print(what)
    result = {"benchmark": "datamodule", "scale": args.scale, "window": args.window, "subsample": args.subsample,
              "batch_size": args.batch_size, "torch_threads": torch.get_num_threads(),
              "load_avg": round(os.getloadavg()[0], 2),
              "windows_per_s_0_workers": round(loader[0], 1), "windows_per_s_1_worker": round(loader[1], 1),
              "policy_windows_per_s": round(consumed, 2) if consumed else None, "policy": what, "target": 5.0}
    if consumed:
        result.update(ratio_0_workers=round(loader[0] / consumed, 1), ratio_1_worker=round(loader[1] / consumed, 1),
                      meets_target=max(loader.values()) / consumed >= 5.0)
        print(f"loader / policy consumption: {loader[0] / consumed:.1f}x (0 workers), "
              f"{loader[1] / consumed:.1f}x (1 worker); target >= 5x")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
