"""Teacher training step time and mask-cache build time, on a synthetic episode dataset.

    python benchmarks/bench_teacher.py [--image-size 64] [--episodes 8] [--steps 10] [--threads 2]

Baselines from the same run: a training step is compared with loading its batch
through the EpisodeDataModule (ratio > 1: the loader keeps up); the mask-cache
build is compared with the teacher's bare forward pass over the same frames
(the rest is PNG decoding and writing). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from tfa_lightning.core.commands import commands_for_task
from tfa_lightning.data.episode import episode_name, write_episode
from tfa_lightning.data.manifest import MANIFEST, build_manifest, write_json_atomic
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.mask_cache import build_mask_cache
from tfa_lightning.lit.teacher import LitTeacher

CONF = Path(__file__).resolve().parents[1] / "conf" / "model" / "teacher.yaml"


def synthetic_dataset(root: Path, episodes: int, size: int, length: int = 40) -> Path:
    """Episodes of random frames in the real folder layout (one command each, round robin)."""
    rng = np.random.default_rng(0)
    commands = commands_for_task("push")
    names: dict[str, list[str]] = {c.name: [] for c in commands}
    for i in range(episodes):
        c = commands[i % len(commands)]
        frames = rng.integers(0, 256, (length, size, size, 3), dtype=np.uint8)
        segs = (rng.random((length, size, size)) < 0.01).astype(np.uint8) * 2
        states = rng.standard_normal((length, 8)).astype(np.float32)
        meta = {"command": c.sentence, "task": c.task, "object": c.object, "colour": c.colour, "seed": i,
                "renderer": "synthetic", "distractors": [], "success": True}
        name = episode_name(i)
        write_episode(root, name, frames, segs, states, states, meta)
        names[c.name].append(name)
    write_json_atomic(root / MANIFEST, build_manifest({"synthetic": True}, commands, episodes, names))
    return root


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    model = yaml.safe_load(CONF.read_text())
    model["epochs"] = 1  # the ${scale.*} interpolation is not needed here
    with tempfile.TemporaryDirectory() as tmp:
        root = synthetic_dataset(Path(tmp) / "push_bench", args.episodes, args.image_size)
        dm = EpisodeDataModule(root, mode="frames", batch_size=int(model["batch_size"]), subsample=1)
        dm.setup()
        teacher = LitTeacher(model, dm.data_info)
        opt = teacher.configure_optimizers()
        loader = dm.train_dataloader()

        t = time.perf_counter()
        batches = [b for _, b in zip(range(args.steps), iter(loader))]
        load_s = (time.perf_counter() - t) / len(batches)

        teacher.log = lambda *a, **k: None  # no Trainer here: the step's logging is a no-op

        def step(b: dict) -> None:
            loss = teacher.training_step(b, 0)  # the real step: words + absent queries + entropy
            opt.zero_grad()
            loss.backward()
            opt.step()

        step(batches[0])  # warm-up
        t = time.perf_counter()
        for b in batches:
            step(b)
        step_s = (time.perf_counter() - t) / len(batches)

        ckpt = Path(tmp) / "teacher.ckpt"
        torch.save({"state_dict": teacher.state_dict(), "hyper_parameters": dict(teacher.hparams)}, ckpt)
        n_frames = sum(len(range(e.length)) for e in dm.train_set.store.episodes + dm.val_set.store.episodes)
        teacher.eval()
        frames = torch.rand(n_frames, 3, args.image_size, args.image_size) * 2 - 1
        tokens = batches[0]["tokens"][:1].expand(n_frames, -1)
        t = time.perf_counter()
        with torch.no_grad():
            for i in range(0, n_frames, 64):
                teacher.mask(frames[i:i + 64], tokens[i:i + 64])
        forward_s = time.perf_counter() - t
        t = time.perf_counter()
        build_mask_cache(ckpt, root, batch_size=64)
        build_s = time.perf_counter() - t

    bs = int(model["batch_size"])
    print(f"teacher step: {step_s * 1e3:.1f} ms per batch of {bs} ({bs / step_s:.0f} frames/s); "
          f"loading that batch: {load_s * 1e3:.1f} ms (loader/step speed ratio {step_s / load_s:.1f}x)")
    print(f"mask cache: {n_frames} frames in {build_s:.2f} s ({n_frames / build_s:.0f} frames/s); "
          f"bare teacher forward {forward_s:.2f} s (build/forward {build_s / forward_s:.1f}x)")
    print(json.dumps({"bench": "teacher", "image_size": args.image_size, "batch_size": bs, "threads": args.threads,
                      "grid": model["grid"], "step_ms": round(step_s * 1e3, 2), "load_ms": round(load_s * 1e3, 2),
                      "loader_over_step": round(step_s / load_s, 2), "mask_frames": n_frames,
                      "mask_build_s": round(build_s, 3), "mask_frames_per_s": round(n_frames / build_s, 1),
                      "mask_build_over_forward": round(build_s / forward_s, 2)}))


if __name__ == "__main__":
    main()
