"""Where a teacher's attention (p) and its region word detector go, per command, on the validation frames of a
dataset: the share of p on the target, on the robot arm (seg label 1) and on the table (0), by episode phase
(recorded step), and the detector's mass for the command's object and colour words on the target and the arm.
Evaluation only (seg labels); session 18's question: why the task=all teacher misses the white towel.
python docs/results/session18-teacher/where_attention_goes.py TEACHER.ckpt data/all_cpu [--commands pick_white_towel ...]"""
import argparse
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import torch
import torch.nn.functional as F

from tfa_lightning.core.commands import COMMANDS, WORD_INDEX
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher

LABELS = {"target": 2, "robot": 1, "table": 0}  # sim.world's segmentation labels
PHASES = [(0, 10), (10, 20), (20, 30), (30, 40), (40, 1000)]

parser = argparse.ArgumentParser()
parser.add_argument("ckpt")
parser.add_argument("data")
parser.add_argument("--commands", nargs="*", default=["pick_white_towel", "pick_white_plate", "push_white_plate"])
parser.add_argument("--subsample", type=int, default=2)
args = parser.parse_args()
torch.set_num_threads(1)
root = Path(args.data)
teacher = load_teacher(args.ckpt)
dm = EpisodeDataModule(root, mode="frames", batch_size=64, subsample=args.subsample)
dm.setup()
p_rows: dict[str, list] = {}
det: dict[tuple[str, str], list] = {}
with torch.no_grad():
    for b in dm.val_dataloader():
        phi, grid = teacher.net.backbone(b["frame"])  # once: the attention and the detector read the same regions
        out = teacher.net.attend(phi, grid, b["tokens"])
        said = torch.sigmoid((teacher.net.detector or teacher.net.tau)(phi))  # [B, k, |V|]
        for i in range(len(b["frame"])):
            cmd = COMMANDS[int(b["command"][i])]
            if cmd.name not in args.commands:
                continue
            ep, step = int(b["episode"][i]), int(b["step"][i])
            seg = torch.from_numpy(iio.imread(root / f"episode_{ep:06d}" / "seg" / f"{step:06d}.png"))[None, None]
            share = {n: F.adaptive_avg_pool2d((seg == lab).float(), grid).flatten() for n, lab in LABELS.items()}
            p_rows.setdefault(cmd.name, []).append([step] + [float((out.p[i] * share[n]).sum()) for n in LABELS])
            for w in (cmd.object.split()[-1], cmd.colour):
                s = said[i, :, WORD_INDEX[w]]
                det.setdefault((cmd.name, w), []).append([float((s * share[n]).sum() / s.sum()) for n in ("target", "robot")]
                                                         + [float(s.max())])
print("| command | recorded steps | frames | p on target | p on the arm | p on the table |\n|---|---|---|---|---|---|")
for name, rows in sorted(p_rows.items()):
    rows = np.array(rows)
    for lo, hi in PHASES + [(0, 1000)]:
        s = (rows[:, 0] >= lo) & (rows[:, 0] < hi)
        if s.any():
            span = "all" if (lo, hi) == (0, 1000) else f"{lo}-{min(hi, rows[:, 0].max() + 1):.0f}"
            print(f"| {name} | {span} | {int(s.sum())} | " + " | ".join(f"{rows[s, j].mean():.3f}" for j in (1, 2, 3)) + " |")
print("\n| command | word | detector mass on target | on the arm | its max over regions |\n|---|---|---|---|---|")
for (name, w), rows in sorted(det.items()):
    print(f"| {name} | {w} | " + " | ".join(f"{v:.3f}" for v in np.mean(rows, 0)) + " |")
