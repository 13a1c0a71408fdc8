"""The one image convention of the package: frames are uint8 [..., H, W, 3] on disk and in the
env, float [..., 3, H, W] in [-1, 1] in the networks. Each direction is written once, here."""

from __future__ import annotations

import numpy as np
import torch


def uint8_to_unit(frames: np.ndarray | torch.Tensor) -> np.ndarray | torch.Tensor:
    """uint8 [..., H, W, 3] -> float32 [..., 3, H, W] in [-1, 1] (numpy in, numpy out; tensor in, tensor out).

    The numpy path stays in numpy: torch's intra-op threads in the main process made this 8x slower
    on a busy 2-core machine (the DataModule's 0-worker loader).
    """
    if isinstance(frames, torch.Tensor):
        return frames.movedim(-1, -3).float() / 127.5 - 1.0
    x = np.moveaxis(frames, -1, -3).astype(np.float32)
    x *= 1 / 127.5
    x -= 1.0
    return x


def unit_to_uint8(images: torch.Tensor) -> np.ndarray:
    """float [..., 3, H, W] in [-1, 1] -> uint8 [..., H, W, 3] numpy (clamped, rounded)."""
    x = ((images.detach().float().cpu().clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8)
    return x.movedim(-3, -1).numpy()
