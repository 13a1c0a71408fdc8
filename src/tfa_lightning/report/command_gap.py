"""Does a trained policy read its command? ``python -m tfa_lightning.report.command_gap DATA CKPT [CKPT ...]``.

On the dataset's validation windows, the action error of each policy (the MDN mode against the
expert's targets, rad^2, ``LitPolicy.action_error``) with the true command and with the words of the
next command of the same task in its place. A policy that ignores I_c scores the same under both
(the gap is ~0); one that follows it acts for the other object and its error rises. The same figure
is logged every validation epoch as ``val/command_gap`` (there against another window's command).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import torch

from tfa_lightning.core.commands import COMMANDS, Command, commands_for_task
from tfa_lightning.lit.datamodule import EpisodeDataModule, trained_targets
from tfa_lightning.lit.policy import load_policy


def _next_of_task(c: Command) -> Command:
    same_task = commands_for_task(c.task)
    return same_task[(same_task.index(c) + 1) % len(same_task)]


_BOWS = torch.stack([torch.from_numpy(c.bag_of_words()) for c in COMMANDS])  # [10, V]
_NEXT = torch.stack([torch.from_numpy(_next_of_task(c).bag_of_words()) for c in COMMANDS])


def next_command_bow(bow: torch.Tensor) -> torch.Tensor:
    """For each window's command words [B, V], the words of the next command of its task (cyclic)."""
    index = (bow[:, None] == _BOWS[None]).all(-1).float().argmax(1)  # which command each row is
    return _NEXT[index]


@torch.no_grad()
def command_gap(ckpt: str | Path, data: str | Path, window: int = 16, subsample: int = 1,
                first: bool = False) -> dict[str, float]:
    """Mean validation action error with the true command and with the next one's words, and their gap;
    ``first``: only each episode's first window (from step 0, the arm at home: where only the command
    tells which object the arm will go to)."""
    module = load_policy(ckpt, flag="CKPT")
    dm = EpisodeDataModule(data, mode="windows", batch_size=32, window=window, subsample=subsample,
                           **trained_targets(module.hparams))
    dm.setup()
    if first:
        dm.val_set.items = [(i, start) for i, start in dm.val_set.items if start == 0]
    true, other, n = 0.0, 0.0, 0
    for batch in dm.val_dataloader():
        frames, targets = batch["frames"], batch["targets"]
        true += module.action_error(module.motor_params(frames, batch["bow"], batch), targets).sum().item()
        swapped = module.motor_params(frames, next_command_bow(batch["bow"]), batch)
        other += module.action_error(swapped, targets).sum().item()
        n += len(frames)
    if not n:
        raise ValueError(f"{data}: the validation split has no windows of {window} steps")
    return {"true": true / n, "other": other / n, "gap": (other - true) / n, "windows": n}


def markdown(rows: dict[str, dict[str, float]]) -> str:
    lines = ["| policy | action error, true command (rad²) | with the next command's words | gap | windows |",
             "|---|---|---|---|---|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['true']:.5f} | {r['other']:.5f} | {r['gap']:+.5f} | {r['windows']} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", help="an episode dataset (data/<task>_<scale>): its validation split is used")
    parser.add_argument("ckpts", nargs="+", help="policy checkpoints")
    parser.add_argument("--names", nargs="*", help="a row name per checkpoint (default: the run folder's name)")
    parser.add_argument("--window", type=int, default=16)
    parser.add_argument("--subsample", type=int, default=1)
    parser.add_argument("--first", action="store_true", help="only each episode's first window (the arm at home)")
    args = parser.parse_args(argv)
    names = args.names or [Path(c).resolve().parent.parent.name for c in args.ckpts]
    if len(names) != len(args.ckpts):
        parser.error(f"--names gives {len(names)} names for {len(args.ckpts)} checkpoints")
    rows = {n: command_gap(c, args.data, args.window, args.subsample, args.first) for n, c in zip(names, args.ckpts)}
    print(markdown(rows), end="")


if __name__ == "__main__":
    main()
