"""Teacher training step against loading its batch; mask-cache build against the bare teacher forward.

    python benchmarks/bench_teacher.py              # the measurement (scale=cpu, conf/model/teacher.yaml)
    python benchmarks/bench_teacher.py --quick      # smoke run (scale=tiny)
    python benchmarks/bench_teacher.py --task all --vs region_context=4   # also: a variant's step / the default's
    python benchmarks/bench_teacher.py --task all --unshared   # also: the step attending every query / the default's
    python benchmarks/bench_teacher.py --task all --profile 10   # also: torch.profiler's table of 10 default steps

On a small dataset of ``--task`` (push by default) collected with ``collect_dataset`` (the scale's frames). Like
with like: the loader is the frames DataModule as train.py builds it for the teacher
(the teacher's batch size and frame subsample, conf/data's workers and in_memory); a step
is LitTeacher's own ``training_step`` (words, absent queries, entropy) with its optimizer,
on batches from that loader (``self.log`` is a no-op here: no Trainer); "load" is drawing
the same number of batches from a fresh loader iterator. The mask-cache build
(``build_mask_cache``: decode PNGs, forward, write .npy) is compared with the teacher's
bare ``mask`` forward (the same checkpoint, loaded the same way) on the same frames
(decoded before the clock, so the difference is decoding and writing) in the same
per-episode chunks. Each
round measures the four sides, the order reversed every other round; the ratios (step /
load: how many times faster the loader is; build / forward: the cost around the network)
are taken per round; medians with min/max and IQR are reported. ``--vs KEY=VALUE...`` adds a fifth
side: the step of a teacher whose config differs in those keys, on the same batches with its own
optimizer, and the ratio variant step / default step. ``--unshared`` adds the step of the same teacher (its
own copy and optimizer, the same batches) with every query of a frame attended, as before session 21, where
the default attends each distinct query once (``models.teacher.distinct_queries``); ratio default / unshared.
Last line: JSON.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import yaml
from _bench import finish, machine, paired_rounds, ratio_line, spread
from bench_train_step import train_config

from tfa_lightning.core.images import uint8_to_unit
from tfa_lightning.data.episode import read_episode
from tfa_lightning.data.manifest import read_manifest
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.mask_cache import build_mask_cache
from tfa_lightning.lit.teacher import LitTeacher, load_teacher
from tfa_lightning.models import teacher as teacher_net
from tfa_lightning.pipeline import plain
from tfa_lightning.rollout.collect import collect_dataset

CHUNK = 64  # build_mask_cache's default batch size


def main() -> None:
    started, before = time.perf_counter(), machine()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default=None, help="conf/scale/* (default: cpu; tiny with --quick)")
    ap.add_argument("--episodes-per-command", type=int, default=None, help="collected (default 2; 1 with --quick)")
    ap.add_argument("--steps", type=int, default=None, help="timed steps (and loaded batches) per round (default 10; 3 with --quick)")
    ap.add_argument("--rounds", type=int, default=None, help="paired rounds (default 4; 2 with --quick)")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: the config's; 1 with --quick)")
    ap.add_argument("--quick", action="store_true", help="smoke run: scale=tiny, 1 episode per command, 2 rounds")
    ap.add_argument("--task", default="push", help="the data collected and the teacher config: push, pick or all "
                                                   "(default push; conf/task/*.yaml holds each task's teacher settings)")
    ap.add_argument("--vs", nargs="+", default=[], metavar="KEY=VALUE",
                    help="also time a teacher with these conf/model/teacher.yaml keys changed, e.g. region_context=4")
    ap.add_argument("--unshared", action="store_true",
                    help="also time the step with every query of a frame attended (no sharing of queries that read "
                         "the same words: the teacher before session 21)")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="after the rounds, profile N default steps (torch.profiler): the ops by self CPU time and "
                         "the share of convolutions (the backbone) in them")
    args = ap.parse_args()
    q = args.quick
    scale = args.scale or ("tiny" if q else "cpu")
    n = args.episodes_per_command or (1 if q else 2)
    steps, rounds = args.steps or (3 if q else 10), args.rounds or (2 if q else 4)
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = train_config([f"scale={scale}", f"task={args.task}"], tmp)  # the task's teacher (conf/task)
        torch.set_num_threads(args.threads or (1 if q else int(cfg.torch_threads)))
        model = plain(cfg.teacher)
        variant = dict(model)
        for item in args.vs:
            key, sep, value = item.partition("=")
            if not sep or key not in model:
                ap.error(f"--vs {item}: give KEY=VALUE with KEY one of conf/model/teacher.yaml's: {sorted(model)}")
            variant[key] = yaml.safe_load(value)
        root = Path(tmp) / args.task
        collect_dataset(root, args.task, n, 0, 2, plain(cfg.sim), progress=False)
        dm = EpisodeDataModule(root, mode="frames", batch_size=int(model["batch_size"]),
                               subsample=int(model["frame_subsample"]), num_workers=int(cfg.data.num_workers),
                               in_memory=bool(cfg.data.in_memory))
        dm.setup("fit")

        def build(cfg_model: dict) -> tuple[LitTeacher, torch.optim.Optimizer]:
            torch.manual_seed(0)
            net = LitTeacher({**cfg_model, "scheduler": "none"}, dm.data_info)  # no Trainer: no schedule
            net.log = lambda *a, **k: None  # no Trainer here: the step's logging is a no-op
            return net, net.configure_optimizers()

        teacher, opt = build(model)
        other, other_opt = build(variant) if args.vs else (None, None)
        loader = dm.train_dataloader()
        batches = [b for _, b in zip(range(steps), iter(loader))]
        bs = len(batches[0]["frame"])

        def step(b: dict, net: LitTeacher = teacher, optimizer: torch.optim.Optimizer = opt) -> None:
            loss = net.training_step(b, 0)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()

        def time_steps(net: LitTeacher = teacher, optimizer: torch.optim.Optimizer = opt) -> dict:
            net.train()
            t = time.perf_counter()
            for b in batches:
                step(b, net, optimizer)
            return {"per_batch": (time.perf_counter() - t) / len(batches)}

        def time_load() -> dict:
            t = time.perf_counter()
            got = [b for _, b in zip(range(len(batches)), iter(loader))]
            return {"per_batch": (time.perf_counter() - t) / len(got)}

        ckpt = Path(tmp) / "teacher.ckpt"
        split = read_manifest(root)["split"]
        episodes = [read_episode(root / name) for name in split["train"] + split["val"]]
        # the build's own inputs (frames and command tokens per episode), decoded before the clock
        inputs = [(uint8_to_unit(torch.from_numpy(e.frames)), torch.from_numpy(e.command.tokens()))
                  for e in episodes]
        lengths = [e.length for e in episodes]
        size = int(dm.data_info["image_size"])

        def time_build() -> dict:
            torch.save({"state_dict": teacher.state_dict(), "hyper_parameters": dict(teacher.hparams)}, ckpt)
            shutil.rmtree(root / "masks", ignore_errors=True)  # a fresh build each round
            t = time.perf_counter()
            build_mask_cache(ckpt, root, batch_size=CHUNK)
            return {"seconds": time.perf_counter() - t}

        def time_forward() -> dict:
            torch.save({"state_dict": teacher.state_dict(), "hyper_parameters": dict(teacher.hparams)}, ckpt)
            net = load_teacher(ckpt)  # the very network the build runs, read the same way
            t = time.perf_counter()
            with torch.no_grad():
                for x, tokens in inputs:
                    for i in range(0, len(x), CHUNK):
                        net.mask(x[i:i + CHUNK], tokens.expand(len(x[i:i + CHUNK]), -1))
            return {"seconds": time.perf_counter() - t}

        step(batches[0])  # warm-up
        sides = {"step": time_steps, "load": time_load, "build": time_build, "forward": time_forward}
        if other is not None:
            step(batches[0], other, other_opt)
            sides["step_vs"] = lambda: time_steps(other, other_opt)
        if args.unshared:
            unshared, unshared_opt = build(model)
            with every_query():
                step(batches[0], unshared, unshared_opt)

            def time_unshared() -> dict:
                with every_query():
                    return time_steps(unshared, unshared_opt)

            sides["unshared"] = time_unshared
        runs, orders = paired_rounds(sides, rounds, lambda r, name, v: f"{name:7s}: " + (
            f"{1e3 * v['per_batch']:8.1f} ms per batch of {bs}" if "per_batch" in v else f"{v['seconds']:6.2f} s"))
        conv_share = profile_steps([batches[i % len(batches)] for i in range(args.profile)], step) \
            if args.profile else None
    frames = sum(lengths)
    loader_x = spread([s["per_batch"] / ld["per_batch"] for s, ld in zip(runs["step"], runs["load"])])
    build_x = spread([b["seconds"] / f["seconds"] for b, f in zip(runs["build"], runs["forward"])])
    med = {k: float(np.median([next(iter(r.values())) for r in v])) for k, v in runs.items()}
    print(f"scale={scale}: {len(lengths)} episodes, {frames} frames of {size}px; batches of {bs} frames "
          f"(subsample {model['frame_subsample']}), grid {model['grid']}, torch threads {torch.get_num_threads()}")
    print(f"teacher step {1e3 * med['step']:.1f} ms per batch ({bs / med['step']:.0f} frames/s); loading a batch "
          f"{1e3 * med['load']:.1f} ms; mask cache {med['build']:.2f} s ({frames / med['build']:.0f} frames/s), "
          f"bare forward {med['forward']:.2f} s (medians of rounds)")
    print(ratio_line("step / load (the loader's head room)", loader_x, "> 1"))
    print(ratio_line("mask-cache build / bare forward", build_x))
    vs_x = None
    if args.vs:
        vs_x = spread([v["per_batch"] / s["per_batch"] for v, s in zip(runs["step_vs"], runs["step"])])
        print(ratio_line(f"step with {' '.join(args.vs)} / default step", vs_x))
    shared_x = None
    if args.unshared:
        shared_x = spread([s["per_batch"] / u["per_batch"] for s, u in zip(runs["step"], runs["unshared"])])
        print(ratio_line("default step / step attending every query (before session 21)", shared_x, "< 1"))
    finish({
        "benchmark": "teacher", "quick": q, "scale": scale, "image_size": size, "batch_size": bs, "grid": model["grid"],
        "threads": torch.get_num_threads(), "steps": steps, "rounds": rounds, "order": orders, "episodes": len(lengths),
        "mask_frames": frames, "step_ms": round(1e3 * med["step"], 2), "load_ms": round(1e3 * med["load"], 2),
        "mask_build_s": round(med["build"], 3), "mask_frames_per_s": round(frames / med["build"], 1),
        "forward_s": round(med["forward"], 3),
        "ratio": {"what": "teacher step / loading its batch", **loader_x},
        "ratio_build": {"what": "mask-cache build / bare teacher forward", **build_x},
        "task": args.task, **({"ratio_vs": {"what": f"step with {' '.join(args.vs)} / default step", **vs_x}}
                              if vs_x else {}),
        **({"ratio_shared": {"what": "default step / step attending every query", **shared_x}} if shared_x else {}),
        **({"profile_steps": args.profile, "conv_share_of_self_cpu": round(conv_share, 3)} if args.profile else {}),
        "target": {"min": 1.0}, "meets_target": loader_x["median"] > 1.0,
    }, before, started)  # fmt: skip


@contextlib.contextmanager
def every_query():
    """Teacher.attend attends every query of a frame (none shared), as the teacher did before session 21."""
    shared = teacher_net.distinct_queries

    def each(words: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        q = torch.arange(words.shape[1], device=words.device).expand(words.shape[0], -1)
        return q, q

    teacher_net.distinct_queries = each
    try:
        yield
    finally:
        teacher_net.distinct_queries = shared


def profile_steps(batches: list[dict], step) -> float:
    """torch.profiler over ``step`` on each batch: prints the ops by self CPU time; returns the share of it
    spent in convolutions (forward and backward: the regions backbone), the rest being mostly attention."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for b in batches:
            step(b)
    ops = prof.key_averages()
    print(ops.table(sort_by="self_cpu_time_total", row_limit=15))
    total = sum(e.self_cpu_time_total for e in ops)
    conv = sum(e.self_cpu_time_total for e in ops if "conv" in e.key.lower())
    print(f"profile of {len(batches)} steps: convolutions {100 * conv / total:.0f}% of self CPU time")
    return conv / total


if __name__ == "__main__":
    main()
