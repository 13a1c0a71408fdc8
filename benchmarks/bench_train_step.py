"""The policy's training step under the configured Lightning Trainer vs a plain PyTorch loop.

    python benchmarks/bench_train_step.py                 # the measurement (scale=cpu, model=tfa)
    python benchmarks/bench_train_step.py --quick         # smoke run (scale=tiny, a few steps)
    python benchmarks/bench_train_step.py --set data.batch_size=8 --set model.visual_frames=null

Like with like: both sides train the same LitPolicy (same config, same seed) on the same
batches from the same DataLoader, with the same D and G updates (zero_grad, backward, the
same per-part ``clip_parts``, step; ``batches_seen`` counted). The Lightning side is the
trainer ``train.py`` builds: ``conf/trainer`` with the CSV logger (``logger=csv``) and the
default callbacks of ``conf/callbacks/default.yaml`` except the rollout callback (it runs
closed-loop episodes every few epochs, a cost of its own: bench_rollout.py), built by the
pipeline's own instantiate helpers; LitPolicy logs every ``log_every_n_steps`` batches as in
training. The plain side is the same module's pieces in a for loop, with no logging.

Timed: ``--steps`` batches per side after ``--warmup`` untimed ones, from the start of the
first timed batch to the end of the last (Lightning: up to ``on_train_epoch_end``, before the
epoch's checkpoint, which is timed apart and reported as a once-per-epoch cost). The ratio
(Lightning / plain per batch) is taken per round; rounds alternate which side runs first; the
result is the median with min/max and IQR. Target (issue 3): <= 1.05. Last line: JSON.
"""

from __future__ import annotations

import argparse
import csv
import logging
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import lightning.pytorch as pl
import torch
from _bench import finish, machine, paired_rounds, ratio_line, spread
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, open_dict
from torch.utils.data import DataLoader

from tfa_lightning.core.commands import COLOUR_CLASSES, COMMANDS, OBJECT_CLASSES, VOCAB
from tfa_lightning.lit.policy import LitPolicy
from tfa_lightning.pipeline import build_module, instantiate_callbacks, instantiate_loggers, plain

CONF = Path(__file__).resolve().parents[1] / "conf"
LEFT_OUT = "rollout"  # the callback not timed here (closed-loop episodes: bench_rollout.py)


def train_config(overrides: list[str], out_dir: str) -> DictConfig:
    """conf/train.yaml as train.py composes it, with ``hydra:runtime.output_dir`` set to ``out_dir``."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=["logger=csv", "trainer.max_epochs=1", *overrides], return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = out_dir
    HydraConfig.instance().set_config(cfg)  # the ${hydra:...} paths of logger and callbacks resolve to out_dir
    return cfg


def synthetic_batches(n: int, b: int, t: int, size: int, masks: bool, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    """n distinct window batches per the Batches contract (docs/ARCHITECTURE.md); content does not change timing."""
    g = torch.Generator().manual_seed(seed)
    cmds = [COMMANDS[i % len(COMMANDS)] for i in range(b)]
    out = []
    for _ in range(n):
        batch = {
            "frames": torch.rand(b, t, 3, size, size, generator=g) * 2 - 1,
            "bow": torch.stack([torch.from_numpy(c.bag_of_words()) for c in cmds]),
            "object": torch.tensor([c.object_id for c in cmds]),
            "colour": torch.tensor([c.colour_id for c in cmds]),
            "states": torch.randn(b, t, 8, generator=g),
            "targets": torch.randn(b, t, 8, generator=g),
        }
        if masks:  # the teacher's mask [T, H, W] and the masked frames, as WindowDataset gives them
            batch["mask"] = (torch.rand(b, t, size, size, generator=g) > 0.8).float()
            batch["masks"] = batch["frames"] * batch["mask"][:, :, None]
        out.append(batch)
    return out


def data_info(size: int) -> dict:
    return {
        "vocab_size": len(VOCAB), "n_objects": len(OBJECT_CLASSES), "n_colours": len(COLOUR_CLASSES),
        "image_size": size, "joint_stats": {"mean": [0.0] * 8, "std": [1.0] * 8},
    }  # fmt: skip


def new_module(cfg: DictConfig) -> LitPolicy:
    """The module as train.py builds it (the model config's ``_target_``), seeded alike for both sides."""
    torch.manual_seed(0)
    module = build_module(dict(plain(cfg.model), task=cfg.task.name), data_info(int(cfg.model.image_size)))
    if not isinstance(module, LitPolicy):
        raise SystemExit(f"model={cfg.model.name} builds a {type(module).__name__}, not a policy: pick a policy model")
    return module


class _Start(pl.Callback):
    """First in the callback list: starts the clock before any other callback's batch hooks."""

    def __init__(self, clock: dict, warmup: int) -> None:
        self.clock, self.warmup = clock, warmup

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if batch_idx == self.warmup:
            self.clock["start"] = time.perf_counter()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        # Callbacks' epoch-end hooks run before the checkpoint callbacks' (Lightning runs those last).
        self.clock["end"] = time.perf_counter()

    def on_train_end(self, trainer, pl_module) -> None:
        self.clock["epoch_end"] = time.perf_counter() - self.clock["end"]


def flat_weights(module: torch.nn.Module) -> torch.Tensor:
    """Every parameter and buffer in one vector: equal on both sides iff they did the same updates."""
    return torch.cat([v.detach().double().flatten() for v in module.state_dict().values()])


def logged_keys(loggers: list) -> dict[str, int]:
    """Per metric, the rows the CSV logger wrote (what the run would leave in csv/metrics.csv)."""
    counts: dict[str, int] = {}
    for lg in loggers:
        path = Path(lg.log_dir) / "metrics.csv"
        if isinstance(lg, pl.loggers.CSVLogger) and path.is_file():
            with path.open() as f:
                for row in csv.DictReader(f):
                    for k, v in row.items():
                        if v != "" and k not in ("epoch", "step"):
                            counts[k] = counts.get(k, 0) + 1
    return counts


def run_lightning(overrides: list[str], batches: list, warmup: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cfg = train_config(overrides, tmp)
        callbacks_cfg = cfg.callbacks.copy()
        with open_dict(callbacks_cfg):
            # best_checkpoint reads its period from the rollout callback's: keep it, drop the callback
            if "best_checkpoint" in callbacks_cfg and LEFT_OUT in callbacks_cfg:
                callbacks_cfg.best_checkpoint.every_n_epochs = callbacks_cfg[LEFT_OUT].every_n_epochs
            callbacks_cfg.pop(LEFT_OUT, None)
        with open_dict(cfg):
            cfg.callbacks = callbacks_cfg
        callbacks = instantiate_callbacks(cfg)
        loggers = instantiate_loggers(cfg, Path(tmp))
        clock: dict = {}
        trainer: pl.Trainer = instantiate(cfg.trainer, logger=loggers or False, callbacks=[_Start(clock, warmup), *callbacks])
        module = new_module(cfg)
        trainer.fit(module, train_dataloaders=DataLoader(batches, batch_size=None))
        if not isinstance(trainer.callbacks[0], _Start):
            raise SystemExit(f"the clock callback is not the first of {trainer.callbacks}: the timings would miss hooks")
        logged = logged_keys(loggers)
        return {"per_batch": (clock["end"] - clock["start"]) / (len(batches) - warmup), "epoch_end_s": clock["epoch_end"],
                "callbacks": [type(c).__name__ for c in trainer.callbacks if not isinstance(c, _Start)],
                "loggers": [type(lg).__name__ for lg in trainer.loggers], "logged": logged,
                "log_every_n_steps": trainer.log_every_n_steps, "batches_seen": int(module.batches_seen),
                "weights": flat_weights(module)}


def run_plain(overrides: list[str], batches: list, warmup: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cfg = train_config(overrides, tmp)
    model = new_module(cfg).train()
    opts = model.configure_optimizers()
    opts = opts[0] if isinstance(opts, tuple) else opts
    opts = opts if isinstance(opts, list) else [opts]

    def update(opt: torch.optim.Optimizer, loss: torch.Tensor) -> None:
        opt.zero_grad()
        loss.backward()
        model.clip_parts(opt)  # the same per-part clipping as LitPolicy's step
        opt.step()

    def step(batch: dict) -> None:  # a function, as training_step: its graph and tensors die when it returns
        inp = model.inputs(batch)
        fwd = model.visual_forward(inp)
        if model.discriminator is not None:
            update(opts[0], model.discriminator_losses(inp, fwd)["d"])
        update(opts[-1], model.generator_losses(inp, fwd)["g"])
        model.batches_seen += 1

    start = 0.0
    for i, batch in enumerate(DataLoader(batches, batch_size=None)):
        if i == warmup:
            start = time.perf_counter()
        step(batch)
    return {"per_batch": (time.perf_counter() - start) / (len(batches) - warmup), "batches_seen": int(model.batches_seen),
            "weights": flat_weights(model)}


def main() -> None:
    started, before = time.perf_counter(), machine()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default="tfa", help="a policy of conf/model (tfa, vae, wo_tfa, just_encoder, ...)")
    p.add_argument("--scale", default=None, help="conf/scale/* (default: cpu; tiny with --quick)")
    p.add_argument("--steps", type=int, default=None, help="timed batches per side and round (default 50; 5 with --quick)")
    p.add_argument("--warmup", type=int, default=None, help="untimed batches first (default 5; 2 with --quick)")
    p.add_argument("--rounds", type=int, default=None, help="paired rounds (default 6; 2 with --quick)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: the config's torch_threads; 1 with --quick)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a Hydra override of conf/train.yaml, e.g. data.batch_size=8 or model.visual_frames=null")
    p.add_argument("--quick", action="store_true", help="smoke run: scale=tiny, 5 steps, 2 rounds, 1 thread")
    args = p.parse_args()
    q = args.quick
    args.scale = args.scale or ("tiny" if q else "cpu")
    steps = args.steps or (5 if q else 50)
    warmup = args.warmup if args.warmup is not None else (2 if q else 5)
    rounds = args.rounds or (2 if q else 6)
    if steps < 1 or warmup < 1:
        raise SystemExit("--steps and --warmup must be >= 1 (the first batch warms up allocators)")
    overrides = [f"model={args.model}", f"scale={args.scale}", *args.set]
    warnings.filterwarnings("ignore")
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)  # Trainer banners, printed outside the clock
    with tempfile.TemporaryDirectory() as tmp:
        cfg = train_config(overrides, tmp)
        threads = args.threads or (1 if q else int(cfg.torch_threads))  # 2 threads on a busy 2-core box: a crawl
        b, t, size = int(cfg.data.batch_size), int(cfg.data.window), int(cfg.model.image_size)
        masks = bool(cfg.model.use_masks)
    torch.set_num_threads(threads)
    batches = synthetic_batches(4, b, t, size, masks)
    batches = [batches[i % len(batches)] for i in range(warmup + steps)]

    sides = {"lightning": lambda: run_lightning(overrides, batches, warmup),
             "plain": lambda: run_plain(overrides, batches, warmup)}
    runs, orders = paired_rounds(sides, rounds, lambda r, name, v: f"{name:9s}: {1000 * v['per_batch']:8.1f} ms/batch")
    light = runs["lightning"][0]
    ratios = spread([a["per_batch"] / b_["per_batch"] for a, b_ in zip(runs["lightning"], runs["plain"])])
    same = all(a["batches_seen"] == b_["batches_seen"] for a, b_ in zip(runs["lightning"], runs["plain"]))
    diff = max(float((a["weights"] - b_["weights"]).abs().max()) for a, b_ in zip(runs["lightning"], runs["plain"]))
    light_ms = statistics.median(1000 * r["per_batch"] for r in runs["lightning"])
    plain_ms = statistics.median(1000 * r["per_batch"] for r in runs["plain"])
    epoch_end = statistics.median(r["epoch_end_s"] for r in runs["lightning"])
    print(f"model={args.model} scale={args.scale}{''.join(' ' + o for o in args.set)}: batch {b} windows x {t} frames of {size}px, "
          f"{steps} timed steps after {warmup} warm-up per side and round, torch threads {threads}")
    print(f"Lightning side: Trainer of conf/trainer (log_every_n_steps={light['log_every_n_steps']}), "
          f"loggers {light['loggers']}, callbacks {light['callbacks']}; "
          f"the {LEFT_OUT} callback of conf/callbacks/default.yaml is left out (closed-loop episodes: bench_rollout.py)")
    print("CSV rows per metric: " + ", ".join(f"{k} {n}" for k, n in light["logged"].items()))
    print(f"same updates: both sides end with batches_seen={light['batches_seen']} ({'equal' if same else 'DIFFERENT'}), "
          f"largest weight difference {diff:.2e} (0: the very same D and G updates)")
    print(f"per batch (median of rounds): lightning {light_ms:.1f} ms, plain {plain_ms:.1f} ms; "
          f"once per epoch (checkpoints, lr monitor): {epoch_end:.2f} s")
    print(ratio_line("lightning / plain per batch", ratios, "<= 1.05"))
    finish({
        "benchmark": "train_step", "quick": q, "model": args.model, "scale": args.scale, "overrides": args.set,
        "batch": b, "window": t, "image_size": size, "threads": threads, "steps": steps, "warmup": warmup,
        "rounds": rounds, "order": orders, "callbacks": light["callbacks"], "loggers": light["loggers"],
        "left_out": [LEFT_OUT], "log_every_n_steps": light["log_every_n_steps"], "csv_rows": light["logged"],
        "lightning_ms_per_batch": round(light_ms, 2), "plain_ms_per_batch": round(plain_ms, 2),
        "epoch_end_s": round(epoch_end, 3), "same_batches_seen": same, "max_weight_diff": diff,
        "ratio": {"what": "lightning / plain per batch", **ratios}, "target": {"max": 1.05},
        "meets_target": ratios["median"] <= 1.05,
    }, before, started)  # fmt: skip


if __name__ == "__main__":
    main()
