"""The validation frames of one command asked with other commands that name the same object: p on its target.
Evaluation only (seg labels). Session 18: is the pick white plate lost in the regions or in the query?
python docs/results/session18-teacher/query_swap.py TEACHER.ckpt data/all_cpu pick_white_plate push_white_plate"""
import sys

import numpy as np
import torch

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher
from tfa_lightning.models.attention_metrics import attention_on_target

torch.set_num_threads(1)
ckpt, data, *names = sys.argv[1:]
index = {c.name: i for i, c in enumerate(COMMANDS)}
teacher = load_teacher(ckpt)
dm = EpisodeDataModule(data, mode="frames", batch_size=64, subsample=3)
dm.setup()
on = {(frames, query): [] for frames in names for query in names}
with torch.no_grad():
    for b in dm.val_dataloader():
        for frames in names:
            keep = b["command"] == index[frames]
            if not keep.any():
                continue
            phi, grid = teacher.net.backbone(b["frame"][keep])  # the regions once, asked with every query
            for query in names:
                tokens = torch.from_numpy(COMMANDS[index[query]].tokens())[None].expand(int(keep.sum()), -1)
                out = teacher.net.attend(phi, grid, tokens)
                v = attention_on_target(out.p, out.grid, b["target_mask"][keep])
                on[frames, query] += v[~v.isnan()].tolist()
print("| frames of | asked with | p on the target | frames |\n|---|---|---|---|")
for (frames, query), v in on.items():
    print(f"| {frames} | {query} | {np.mean(v):.3f} | {len(v)} |")
