"""Probe: does glibc's handing freed tensors back to the OS cost the teacher's training step?

    python benchmarks/probe_malloc.py --data data/all_cpu --malloc default
    python benchmarks/probe_malloc.py --data data/all_cpu --malloc held

One process per side (glibc's dynamic mmap threshold cannot be restored once set), so run the sides
alternately, several times (docs/STATUS.md says how it was run). ``held`` is what train.py does
(``core.cpu.cpu_settings``: glibc's M_MMAP_THRESHOLD and M_TRIM_THRESHOLD raised by ``mallopt``),
so freed blocks stay in the heap instead of coming back as fresh zeroed pages; ``default`` leaves
glibc as it is. The work: ``LitTeacher.training_step`` with its optimizer on batches of the frames
DataModule as train.py builds it for the teacher (conf/model/teacher.yaml, the task's frame
subsample); ``--warmup`` untimed steps, then ``--steps`` timed. Prints seconds per step, and the
process's minor page faults and system seconds over the timed steps, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="a collected dataset (e.g. data/all_cpu)")
    ap.add_argument("--malloc", choices=("default", "held"), required=True)
    ap.add_argument("--task", default="all", help="conf/task (its teacher_frame_subsample)")
    ap.add_argument("--scale", default="cpu", help="conf/scale (the data's)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    import torch
    from hydra import compose, initialize_config_dir

    from tfa_lightning.core.cpu import cpu_settings
    from tfa_lightning.lit.datamodule import EpisodeDataModule
    from tfa_lightning.lit.teacher import LitTeacher
    from tfa_lightning.pipeline import plain

    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose("train", overrides=["model=teacher", f"task={args.task}", f"scale={args.scale}"])
    cpu_settings(args.threads, hold_memory=args.malloc == "held")  # as train.py (held), or glibc's default
    torch.manual_seed(0)
    tcfg = plain(cfg.model)
    dm = EpisodeDataModule(args.data, mode="frames", batch_size=int(tcfg["batch_size"]),
                           subsample=int(tcfg["frame_subsample"]))
    dm.setup("fit")
    module = LitTeacher(tcfg, dm.data_info)
    module.log = lambda *a, **k: None  # no Trainer
    opt = torch.optim.Adam(module.parameters(), lr=float(tcfg["lr"]))

    def forever():
        while True:
            yield from dm.train_dataloader()

    batches = forever()

    def step() -> None:
        loss = module.training_step(next(batches), 0)
        opt.zero_grad()
        loss.backward()
        opt.step()

    for _ in range(args.warmup):
        step()
    before, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for _ in range(args.steps):
        step()
    wall, after = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
    out = {"probe": "malloc", "malloc": args.malloc, "steps": args.steps, "s_per_step": wall / args.steps,
           "minor_faults_per_step": (after.ru_minflt - before.ru_minflt) / args.steps,
           "system_s_per_step": (after.ru_stime - before.ru_stime) / args.steps,
           "user_s_per_step": (after.ru_utime - before.ru_utime) / args.steps}
    print(f"{args.malloc}: {out['s_per_step']:.3f} s/step, {out['minor_faults_per_step']:.0f} minor faults/step, "
          f"system {out['system_s_per_step']:.3f} s/step, user {out['user_s_per_step']:.3f} s/step")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
