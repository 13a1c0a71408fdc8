"""Where a teacher's attention goes, per command: the share of p on each segmentation label (table,
robot, target, each distractor by name) over the validation frames (every 3rd), p on target in each
quarter of the episode, and p on target per validation episode (those two, like the validation
metric, leave out frames where the target is hidden).
python docs/results/session8-teacher-all/where_attention.py TEACHER_CKPT DATA"""
import sys
from collections import defaultdict

import numpy as np
import torch

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher
from tfa_lightning.models.attention_metrics import attention_on_target

torch.set_num_threads(2)
teacher = load_teacher(sys.argv[1])
dm = EpisodeDataModule(sys.argv[2], mode="frames", batch_size=64, subsample=3)
dm.setup()
store = dm.val_set.store
position = {e.index: i for i, e in enumerate(store.episodes)}
shares: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
frames: dict[str, int] = defaultdict(int)
quarters: dict[tuple[str, int], list[float]] = defaultdict(list)
per_episode: dict[tuple[str, int], list[float]] = defaultdict(list)
with torch.no_grad():
    for b in dm.val_dataloader():
        out = teacher.net(b["frame"], b["tokens"])
        rows = [position[int(e)] for e in b["episode"]]
        seg = torch.from_numpy(np.stack([store.seg(i, int(t)) for i, t in zip(rows, b["step"])]).astype(np.int64))
        labels = {0: "table", 1: "robot", 2: "target"}  # sim.world's labels; distractor j is 3 + j
        on_target = attention_on_target(out.p, out.grid, seg == 2)  # NaN where the target is hidden (left out)
        share = {label: attention_on_target(out.p, out.grid, seg == label).nan_to_num(0.0)
                 for label in range(int(seg.max()) + 1)}
        for k, i in enumerate(rows):
            name = COMMANDS[int(b["command"][k])].name
            names = {**labels, **{3 + j: d for j, d in enumerate(store.episodes[i].meta["distractors"])}}
            for label, what in names.items():
                if label in share:
                    shares[name][what] += float(share[label][k])
            frames[name] += 1
            on = float(on_target[k])
            if np.isnan(on):
                continue
            per_episode[(name, i)].append(on)
            quarters[(name, min(3, 4 * int(b["step"][k]) // store.episodes[i].length))].append(on)
for name in sorted(shares):
    top = sorted(((w, v / frames[name]) for w, v in shares[name].items()), key=lambda kv: -kv[1])[:5]
    episodes = sorted(np.mean(v) for (n, _), v in per_episode.items() if n == name)
    print(name, " ".join(f"{w}:{v:.2f}" for w, v in top),
          "| quarters:", " ".join(f"{np.mean(quarters[(name, q)]):.2f}" for q in range(4)),
          "| p on target per episode:", " ".join(f"{x:.1f}" for x in episodes))
