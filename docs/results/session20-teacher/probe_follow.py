"""Per command on validation frames: p on target; the follow term's target q (softmax over regions of the
detector's log-probability of the query's colour and object words, T = 1 and 0.3) on target; and how surely
the query names its least sure content word.

    python docs/results/session20-teacher/probe_follow.py TEACHER.ckpt data/all_cpu
"""

import sys

import torch
import torch.nn.functional as F

from tfa_lightning.core.commands import COMMANDS, CONTENT_INDEX
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher
from tfa_lightning.models.attention_metrics import attention_on_target

torch.set_num_threads(1)
teacher = load_teacher(sys.argv[1])
dm = EpisodeDataModule(sys.argv[2], mode="frames", batch_size=64, subsample=6)
dm.setup()
content = torch.zeros(len(teacher._content))
content[list(CONTENT_INDEX)] = 1
rows: dict[str, list] = {}
with torch.no_grad():
    for b in dm.val_dataloader():
        phi, grid = teacher.net.backbone(b["frame"])
        out = teacher.net.attend(phi, grid, b["tokens"])
        c = b["bow"] * content
        score = torch.einsum("bkv,bv->bk", F.logsigmoid(teacher.net.detector(phi)), c)
        for t in (1.0, 0.3):
            rows.setdefault(f"q_T{t}", []).append((b["command"], attention_on_target(torch.softmax(score / t, -1), grid,
                                                                                   b["target_mask"])))
        rows.setdefault("p", []).append((b["command"], attention_on_target(out.p, grid, b["target_mask"])))
        sure = torch.where(c > 0, torch.sigmoid(out.word_logits), torch.ones_like(c)).amin(-1)
        rows.setdefault("least_sure_word", []).append((b["command"], sure))
for name, values in rows.items():
    command = torch.cat([r[0] for r in values])
    v = torch.cat([r[1] for r in values])
    cells = [f"{c.name}={v[(command == i) & ~v.isnan()].mean():.3f}" for i, c in enumerate(COMMANDS)]
    print(name, " ".join(cells))
