"""Random shifts of training windows (beyond the paper; DrQ, Kostrikov et al. 2021; RAD, Laskin et al. 2020).

Each window is padded by ``pad`` pixels (edges replicated) and cropped back at a random offset, the
same offset for all its frames and for its masks, so a window stays a consistent clip of one scene.
Tried because with a few hundred scenes the encoder fits where each training scene's objects are
instead of learning to find the named one. At 4 px on push it hurt: 8.8 +- 3.5% strict on test over two
training seeds against 38.8% unshifted (docs/results/session9-command/), so it is off by default.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def random_shift(windows: list[torch.Tensor], pad: int, generator: torch.Generator | None = None) -> list[torch.Tensor]:
    """Shift each of B windows by one random (dy, dx) in [-pad, pad]^2, the same for every tensor given.

    ``windows``: tensors [B, T, C, H, W] or [B, T, H, W] of one batch (frames, masked frames, masks).
    """
    if pad <= 0:
        return windows
    b, t = windows[0].shape[:2]
    h, w = windows[0].shape[-2:]
    offsets = torch.randint(0, 2 * pad + 1, (b, 2), generator=generator).tolist()
    out = []
    for x in windows:
        if x.shape[:2] != (b, t) or x.shape[-2:] != (h, w):
            raise ValueError(f"random_shift: every tensor must be [B={b}, T={t}, ..., {h}, {w}], got {tuple(x.shape)}")
        flat = x.reshape(b * t, -1, h, w)
        padded = F.pad(flat, (pad, pad, pad, pad), mode="replicate").view(b, t, -1, h + 2 * pad, w + 2 * pad)
        crops = torch.stack([padded[i, :, :, dy:dy + h, dx:dx + w] for i, (dy, dx) in enumerate(offsets)])
        out.append(crops.view_as(x))
    return out
