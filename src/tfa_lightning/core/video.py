"""The one video writer: uint8 [T, H, W, 3] frames -> mp4, written whole or not at all."""

from __future__ import annotations

from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np

from tfa_lightning.core.files import atomic_path


def write_video(frames: np.ndarray, path: str | Path, fps: int = 10, size: int | None = None) -> Path:
    """An mp4 of ``frames`` at the control rate (10 Hz); ``size`` upscales (nearest) to size x size.

    Written under a hidden name and renamed, so a killed run never leaves a truncated video.
    macro_block_size=1 keeps small frames (32 x 32, 64 x 64) at their size instead of padding them.
    """
    if size is not None:
        frames = [cv2.resize(f, (size, size), interpolation=cv2.INTER_NEAREST) for f in frames]
    with atomic_path(path) as tmp:
        imageio.mimsave(tmp, list(frames), fps=fps, macro_block_size=1)
    return Path(path)
