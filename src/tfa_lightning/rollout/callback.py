"""Closed-loop rollouts during training, so ModelCheckpoint can keep the policy that acts best.

Every ``every_n_epochs`` epochs and at the last epoch, rank zero runs
:func:`evaluate` on validation-range scenes (``core.seeds``: never the test scenes
that train.py and eval.py report) on a copy of the live module (``agent_spec``), inside
``isolate_rng`` so training's random streams are untouched, and broadcasts the
numbers to every rank. It logs ``rollout/success`` (overall), per task and per
command, writes the episode records, a few videos and a grid of x, x', m, m'
from a validation batch under ``out_dir/epoch_NNN/``, and sends the media to
wandb when a WandbLogger is attached.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning.pytorch as L
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.utilities.seed import isolate_rng

from tfa_lightning.core.images import unit_to_uint8
from tfa_lightning.core.video import write_video
from tfa_lightning.report import tables
from tfa_lightning.report.gorilla import image_rows
from tfa_lightning.rollout.agent import agent_spec
from tfa_lightning.rollout.evaluate import evaluate, resolve_commands


class RolloutCallback(L.Callback):
    def __init__(
        self,
        every_n_epochs: int = 5,
        episodes_per_command: int = 4,
        task: str = "push",
        commands: list[str] | None = None,
        sim: dict | None = None,
        disturbance: dict | None = None,
        workers: int = 2,
        n_videos: int = 2,
        start_seed: int = 0,
        out_dir: str | None = None,
    ) -> None:
        if every_n_epochs < 1:
            raise ValueError(f"callbacks.rollout.every_n_epochs must be >= 1, got {every_n_epochs}; "
                             "remove the callback (~callbacks.rollout ~callbacks.best_checkpoint) to turn rollouts off")
        self.every_n_epochs = every_n_epochs
        self.episodes_per_command = episodes_per_command
        self.commands = resolve_commands(list(commands) if commands else task)  # a bad command fails now
        self.sim = dict(sim or {})
        self.disturbance = dict(disturbance) if disturbance else None
        self.workers, self.n_videos, self.start_seed = workers, n_videos, start_seed
        self.out_dir = Path(out_dir) if out_dir else None
        self._evaluated_step = -1

    # ------------------------------------------------------------ hooks
    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.sanity_checking or trainer.fast_dev_run:
            return
        last_epoch = trainer.max_epochs is not None and trainer.current_epoch + 1 >= trainer.max_epochs
        if (trainer.current_epoch + 1) % self.every_n_epochs and not last_epoch:
            return
        # Logged in the same hook, before ModelCheckpoint's (Lightning runs checkpoints last).
        for key, value in self.run(trainer, pl_module).items():
            pl_module.log(key, value, on_step=False, on_epoch=True, sync_dist=False)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        # Training stopped between scheduled rollouts (max_steps, early stop): judge the final policy too.
        if trainer.fast_dev_run or self._evaluated_step == trainer.global_step:
            return
        metrics = self.run(trainer, pl_module)
        for logger in trainer.loggers:
            logger.log_metrics(metrics, step=trainer.global_step)

    # ------------------------------------------------------------ work
    def run(self, trainer: L.Trainer, pl_module: L.LightningModule) -> dict[str, float]:
        """Evaluate on rank zero, broadcast the metrics to all ranks."""
        metrics = None
        if trainer.is_global_zero:
            with isolate_rng():
                metrics = self._evaluate(trainer, pl_module)
        metrics = trainer.strategy.broadcast(metrics, src=0)
        self._evaluated_step = trainer.global_step
        return metrics

    def policy_spec(self, pl_module: L.LightningModule) -> dict[str, Any]:
        """The policy the rollouts run (``rollout.policies`` spec): a copy of the live module."""
        return {"kind": "agent_spec", "spec": agent_spec(pl_module)}

    def _evaluate(self, trainer: L.Trainer, pl_module: L.LightningModule) -> dict[str, float]:
        results = evaluate(
            self.policy_spec(pl_module),
            self.commands,
            self.episodes_per_command,
            start_seed=self.start_seed,
            seed_range="val",  # choosing a checkpoint never touches the test scenes that report it
            sim=self.sim,
            disturbance=self.disturbance,
            workers=self.workers,
            keep_frames=self.n_videos,
        )
        records = [r.record() for r in results]
        agg = tables.aggregate(records, disturbed=self.disturbance is not None)
        metrics = rollout_metrics(agg)
        if self.out_dir is not None:
            folder = self.out_dir / f"epoch_{trainer.current_epoch:03d}"
            payload = tables.results_payload(
                {"benign" if self.disturbance is None else "disturbed": records},
                {"method": getattr(pl_module, "hparams", {}).get("model", {}).get("name", "policy"),
                 "epoch": trainer.current_epoch, "global_step": trainer.global_step},
            )
            tables.write_results(folder, payload, overwrite=True)  # a resumed run redoes its epoch
            videos = [write_video(r.frames, folder / f"video_{i}_{r.seed}.mp4") for i, r in enumerate(results)
                      if r.frames is not None]
            grid = self._reconstruction_grid(trainer, pl_module, folder / "reconstructions.png")
            self._to_wandb(trainer, videos, grid)
        return metrics

    def _reconstruction_grid(self, trainer: L.Trainer, pl_module: L.LightningModule, path: Path) -> Path | None:
        """x, x', m, m' over the first validation window (None without val data or a generator)."""
        dm = trainer.datamodule
        reconstruct = getattr(pl_module, "reconstruct", None)
        if dm is None or reconstruct is None:
            return None
        batch = next(iter(dm.val_dataloader()), None)
        if batch is None:
            return None
        frames = batch["frames"][0].to(pl_module.device)  # the first window, [T, 3, H, W] in [-1, 1]
        bow = batch["bow"][:1].to(pl_module.device).expand(len(frames), -1)
        was_training = pl_module.training
        pl_module.eval()
        try:
            x_prime, m_prime = reconstruct(frames, bow)
        except ValueError:  # a model without a generator (Just Encoder): nothing to draw
            return None
        finally:
            pl_module.train(was_training)
        rows = {"x": unit_to_uint8(frames), "x'": unit_to_uint8(x_prime)}
        if "masks" in batch and m_prime is not None:
            rows.update({"m": unit_to_uint8(batch["masks"][0]), "m'": unit_to_uint8(m_prime)})
        return image_rows(rows, path, column_titles=[f"t={t}" for t in range(len(frames))])

    def _to_wandb(self, trainer: L.Trainer, videos: list[Path], grid: Path | None) -> None:
        for logger in trainer.loggers:
            if isinstance(logger, WandbLogger):
                if videos:
                    logger.log_video("rollout/videos", [str(v) for v in videos], step=trainer.global_step)
                if grid is not None:
                    logger.log_image("rollout/reconstructions", [str(grid)], step=trainer.global_step)


def rollout_metrics(agg: dict[str, Any]) -> dict[str, float]:
    """rollout/success overall, rollout/success_<task>, rollout/<command name>."""
    metrics = {"rollout/success": float(agg["overall"]["rate"] or 0.0)}
    metrics.update({f"rollout/success_{t}": float(c["rate"]) for t, c in agg["tasks"].items()})
    metrics.update({f"rollout/{c['name']}": float(c["rate"]) for c in agg["commands"].values()})
    return metrics

