"""Where a teacher's attention goes, per command: the share of p on each segmentation label (table,
robot, target, each distractor by name) over the validation frames (every 3rd), and p on target per
validation episode. python docs/results/session8-teacher-all/where_attention.py TEACHER_CKPT DATA"""
import sys
from collections import defaultdict

import numpy as np
import torch
import torch.nn.functional as F

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher

torch.set_num_threads(2)
teacher = load_teacher(sys.argv[1])
dm = EpisodeDataModule(sys.argv[2], mode="frames", batch_size=64, subsample=3)
dm.setup()
store = dm.val_set.store
position = {e.index: i for i, e in enumerate(store.episodes)}
shares: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
frames: dict[str, int] = defaultdict(int)
per_episode: dict[tuple[str, int], list[float]] = defaultdict(list)
with torch.no_grad():
    for b in dm.val_dataloader():
        out = teacher.net(b["frame"], b["tokens"])
        p = out.p.view(-1, 1, *out.grid)
        for k in range(len(p)):
            i = position[int(b["episode"][k])]
            seg = torch.from_numpy(store.seg(i, int(b["step"][k])).astype(np.int64))
            pu = F.interpolate(p[k:k + 1], size=tuple(seg.shape), mode="nearest")[0, 0]
            pu = pu / pu.sum()
            name = COMMANDS[int(b["command"][k])].name
            labels = {0: "table", 1: "robot", 2: "target"}
            labels.update({3 + j: d for j, d in enumerate(store.episodes[i].meta["distractors"])})  # sim.world's labels
            for label, what in labels.items():
                shares[name][what] += float(pu[seg == label].sum())
            frames[name] += 1
            per_episode[(name, i)].append(float(pu[seg == 2].sum()))
for name in sorted(shares):
    top = sorted(((w, v / frames[name]) for w, v in shares[name].items()), key=lambda kv: -kv[1])[:5]
    episodes = sorted(np.mean(v) for (n, _), v in per_episode.items() if n == name)
    print(name, " ".join(f"{w}:{v:.2f}" for w, v in top), "| p on target per episode:",
          " ".join(f"{x:.1f}" for x in episodes))
