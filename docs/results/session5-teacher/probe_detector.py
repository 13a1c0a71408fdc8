"""Probe: a teacher's attention and region-detector maps on white-plate validation frames."""
import sys
import numpy as np, torch, cv2
from tfa_lightning.lit.teacher import load_teacher
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.core.commands import WORD_INDEX, parse_command, COMMANDS

ckpt, root = sys.argv[1], sys.argv[2]
t = load_teacher(ckpt)
dm = EpisodeDataModule(root, mode="frames", batch_size=64, subsample=3); dm.setup()
want = COMMANDS.index(parse_command("push the white plate from left to right"))
rows = []
with torch.no_grad():
    for b in dm.val_dataloader():
        sel = (b["command"] == want).nonzero().flatten()[:6]
        if len(sel) == 0: continue
        f = b["frame"][sel]; out = t.net(f, b["tokens"][sel])
        phi, grid = t.net.backbone(f)
        r = torch.sigmoid(t.net.detector(phi)) if t.net.detector is not None else None
        for i in range(len(sel)):
            img = ((f[i].permute(1, 2, 0).numpy() + 1) * 127.5).astype(np.uint8)
            cols = [img]
            def heat(v):
                v = v.view(*grid).numpy(); v = v / max(v.max(), 1e-8)
                h = cv2.resize((v * 255).astype(np.uint8), img.shape[:2][::-1], interpolation=cv2.INTER_NEAREST)
                return np.repeat(h[..., None], 3, -1)
            cols.append(heat(out.p[i]))
            if r is not None:
                for w in ("plate", "white", "towel"):
                    cols.append(heat(r[i, :, WORD_INDEX[w]]))
            tm = b["target_mask"][sel][i].numpy().astype(np.uint8) * 255
            cols.append(np.repeat(tm[..., None], 3, -1))
            rows.append(np.concatenate(cols, 1))
        if len(rows) >= 6: break
big = np.concatenate(rows, 0)
big = cv2.resize(big, (big.shape[1] * 3, big.shape[0] * 3), interpolation=cv2.INTER_NEAREST)
cv2.imwrite(sys.argv[3], cv2.cvtColor(big, cv2.COLOR_RGB2BGR))
print("cols: frame, p, det plate, det white, det towel, target")
