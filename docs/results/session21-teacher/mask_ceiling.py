"""The mask pipeline's ceiling on issue 10's mask bar: an oracle p (the target's pixel share of each region, a
perfect teacher spread over the object) through ``teacher_mask`` (resize + blur), and the checkpoint's own p,
at several mask settings; the share of each mask on the target, per command (every 6th validation frame).

    python docs/results/session21-teacher/mask_ceiling.py TEACHER.ckpt data/all_cpu
"""

from __future__ import annotations

import sys

import numpy as np
import torch
import torch.nn.functional as F

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher
from tfa_lightning.models.attention_metrics import attention_on_target, mask_share
from tfa_lightning.models.mask import teacher_mask

SETTINGS = {"sigma 0.5 (default)": {"variant": "gaussian", "sigma": 0.5},
            "sigma 0.25": {"variant": "gaussian", "sigma": 0.25},
            "sigma 0": {"variant": "gaussian", "sigma": 0.0}, "authors": {"variant": "authors"}}


@torch.no_grad()
def main(ckpt: str, root: str) -> None:
    teacher = load_teacher(ckpt)
    dm = EpisodeDataModule(root, mode="frames", batch_size=64, subsample=6)
    dm.setup()
    acc: dict[str, dict[str, list[float]]] = {}
    for batch in dm.val_dataloader():
        out = teacher.net(batch["frame"], batch["tokens"])
        target = batch["target_mask"].float()
        size = tuple(target.shape[-2:])
        oracle = F.adaptive_avg_pool2d(target[:, None], out.grid).flatten(1)
        oracle = oracle / oracle.sum(1, keepdim=True).clamp_min(1e-8)
        values = {"teacher p on its regions": attention_on_target(out.p, out.grid, batch["target_mask"])}
        for name, options in SETTINGS.items():
            values[f"teacher mask, {name}"] = mask_share(teacher_mask(out.p, out.grid, size, **options), target)
            values[f"oracle mask, {name}"] = mask_share(teacher_mask(oracle, out.grid, size, **options), target)
        for k in range(len(target)):
            command = COMMANDS[int(batch["command"][k])].name
            for m, v in values.items():
                if not v[k].isnan():
                    acc.setdefault(m, {}).setdefault(command, []).append(float(v[k]))
    print("| on target | min over commands | mean |\n|---|---|---|")
    for m, per in acc.items():
        means = [float(np.mean(v)) for v in per.values()]
        print(f"| {m} | {min(means):.3f} | {np.mean(means):.3f} |")


if __name__ == "__main__":
    main(*sys.argv[1:3])
