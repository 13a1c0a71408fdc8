"""The one video writer: uint8 [T, H, W, 3] frames -> mp4, written whole or not at all."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np


def write_video(frames: np.ndarray, path: str | Path, fps: int = 10, size: int | None = None) -> Path:
    """An mp4 of ``frames`` at the control rate (10 Hz); ``size`` upscales (nearest) to size x size.

    Written under a hidden name and renamed, so a killed run never leaves a truncated video.
    macro_block_size=1 keeps small frames (32 x 32, 64 x 64) at their size instead of padding them.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if size is not None:
        frames = [cv2.resize(f, (size, size), interpolation=cv2.INTER_NEAREST) for f in frames]
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    imageio.mimsave(tmp, list(frames), fps=fps, macro_block_size=1)
    os.replace(tmp, path)
    return path
