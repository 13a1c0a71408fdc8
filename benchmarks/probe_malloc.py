"""Probe: does glibc's handing freed tensors back to the OS cost the teacher's training step?

    python benchmarks/probe_malloc.py --data data/all_cpu --malloc default
    python benchmarks/probe_malloc.py --data data/all_cpu --malloc held
    python benchmarks/probe_malloc.py --work policy --ckpt outputs/push-tfa-cpu-seed0/checkpoints/last.ckpt \
        --data data/push_cpu --malloc default|held

One process per side (glibc's dynamic mmap threshold cannot be restored once set), so run the sides
alternately, several times (docs/STATUS.md says how it was run). ``held`` is what train.py does
(``core.cpu.cpu_settings``: glibc's M_MMAP_THRESHOLD and M_TRIM_THRESHOLD raised by ``mallopt``),
so freed blocks stay in the heap instead of coming back as fresh zeroed pages; ``default`` leaves
glibc as it is. The work: ``LitTeacher.training_step`` with its optimizer on batches of the frames
DataModule as train.py builds it for the teacher (conf/model/teacher.yaml, the task's frame
subsample); or (``--work policy``) a policy checkpoint's D and G losses, forward and backward, on real
windows of ``--data`` with its mask cache (``bench_denormal.py``'s step, the checkpoint's weights
restored each step); ``--warmup`` untimed steps, then ``--steps`` timed. Prints seconds per step, and the
process's minor page faults and system seconds over the timed steps, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path


def teacher_step(args):
    """``LitTeacher.training_step`` and its optimizer's step on the frames DataModule, as train.py builds them."""
    from hydra import compose, initialize_config_dir

    from tfa_lightning.lit.datamodule import EpisodeDataModule
    from tfa_lightning.lit.teacher import LitTeacher
    from tfa_lightning.pipeline import plain

    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose("train", overrides=["model=teacher", f"task={args.task}", f"scale={args.scale}"])
    tcfg = plain(cfg.model)
    dm = EpisodeDataModule(args.data, mode="frames", batch_size=int(tcfg["batch_size"]),
                           subsample=int(tcfg["frame_subsample"]))
    dm.setup("fit")
    module = LitTeacher(tcfg, dm.data_info)
    module.log = lambda *a, **k: None  # no Trainer
    opt = module.configure_optimizers()  # the optimizer train.py's Trainer steps

    def forever():
        while True:
            yield from dm.train_dataloader()

    batches = forever()

    def step() -> None:
        loss = module.training_step(next(batches), 0)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step


def policy_step(args):
    """A policy checkpoint's D and G losses, forward and backward, on real windows (bench_denormal.py's step)."""
    import itertools

    from bench_denormal import _batches, _module, dg_step

    module = _module(args.ckpt).train()
    weights = {k: v.clone() for k, v in module.state_dict().items()}
    shape = (16, 16) if args.ckpt else (2, 4)  # (batch, window): the cpu scale's, or a smoke run's
    batches = itertools.cycle(_batches(module, args.data if args.ckpt else None, 8, *shape))

    def step() -> None:
        module.load_state_dict(weights)
        dg_step(module, next(batches))

    return step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="a collected dataset (e.g. data/all_cpu)")
    ap.add_argument("--work", choices=("teacher", "policy"), default="teacher")
    ap.add_argument("--ckpt", help="--work policy: a trained policy checkpoint (none: fresh tiny weights on "
                                   "random windows, a smoke run)")
    ap.add_argument("--malloc", choices=("default", "held"), required=True)
    ap.add_argument("--task", default="all", help="conf/task (its teacher_frame_subsample)")
    ap.add_argument("--scale", default="cpu", help="conf/scale (the data's)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    import torch

    from tfa_lightning.core.cpu import cpu_settings

    cpu_settings(args.threads, hold_memory=args.malloc == "held")  # as train.py (held), or glibc's default
    torch.manual_seed(0)
    step = policy_step(args) if args.work == "policy" else teacher_step(args)
    for _ in range(args.warmup):
        step()
    before, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for _ in range(args.steps):
        step()
    wall, after = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
    out = {"probe": "malloc", "work": args.work, "malloc": args.malloc, "steps": args.steps, "s_per_step": wall / args.steps,
           "minor_faults_per_step": (after.ru_minflt - before.ru_minflt) / args.steps,
           "system_s_per_step": (after.ru_stime - before.ru_stime) / args.steps,
           "user_s_per_step": (after.ru_utime - before.ru_utime) / args.steps}
    print(f"{args.malloc}: {out['s_per_step']:.3f} s/step, {out['minor_faults_per_step']:.0f} minor faults/step, "
          f"system {out['system_s_per_step']:.3f} s/step, user {out['user_s_per_step']:.3f} s/step")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
