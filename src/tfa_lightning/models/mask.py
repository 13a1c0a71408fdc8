"""The teacher's mask: attention p over the grid -> a [0, 1] map the size of the frame.

``gaussian`` (the paper, Sec. 3.1): p reshaped to the grid, resized bilinearly
to the frame, smoothed with a Gaussian filter, normalised so its maximum is 1.
``authors`` (the authors' code, REFERENCE.md): p resized to a 28 x 28 map,
max-pooled 7 x 7 (stride 1, so the map keeps its size and peaks grow into
blobs), values under ``threshold`` x max zeroed, resized bilinearly to the frame.
The masked frame is m = x * mask for x in [-1, 1] (masked-out pixels become 0).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

VARIANTS = ("gaussian", "authors")


def attention_grid(p: Tensor, grid: tuple[int, int]) -> Tensor:
    """p [B, k] -> [B, 1, h, w] (regions are row-major)."""
    h, w = grid
    if p.shape[1] != h * w:
        raise ValueError(f"attention has {p.shape[1]} regions but grid {grid} has {h * w}")
    return p.view(p.shape[0], 1, h, w)


def gaussian_blur(x: Tensor, sigma: float) -> Tensor:
    """Separable Gaussian smoothing of [B, 1, H, W] with std ``sigma`` pixels (edges replicated)."""
    if sigma <= 0:
        return x
    r = max(1, math.ceil(3 * sigma))
    t = torch.arange(-r, r + 1, dtype=x.dtype, device=x.device)
    k = torch.exp(-0.5 * (t / sigma) ** 2)
    k = k / k.sum()
    x = F.conv2d(F.pad(x, (r, r, 0, 0), mode="replicate"), k.view(1, 1, 1, -1))
    return F.conv2d(F.pad(x, (0, 0, r, r), mode="replicate"), k.view(1, 1, -1, 1))


def unit_max(x: Tensor) -> Tensor:
    """Each map [..., H, W] over its maximum (max 1; an all-zero map stays 0)."""
    return x / x.amax(dim=(-2, -1), keepdim=True).clamp_min(1e-12)


def teacher_mask(p: Tensor, grid: tuple[int, int], size: tuple[int, int], variant: str = "gaussian",
                 sigma: float = 0.5, authors_size: int = 28, authors_pool: int = 7,
                 threshold: float = 0.95) -> Tensor:
    """The mask [B, H, W] in [0, 1] (max 1 per frame) for attention ``p`` [B, k] on ``grid``.

    ``sigma`` is in grid cells (scales with the frame size): 0.5 smooths over about one region.
    """
    a = attention_grid(p, grid)
    if variant == "gaussian":
        m = F.interpolate(a, size=size, mode="bilinear", align_corners=False)
        m = gaussian_blur(m, sigma * size[0] / grid[0])
    elif variant == "authors":
        m = F.interpolate(a, size=(authors_size, authors_size), mode="bilinear", align_corners=False)
        m = unit_max(F.max_pool2d(m, authors_pool, stride=1, padding=authors_pool // 2))
        m = F.interpolate(m * (m >= threshold), size=size, mode="bilinear", align_corners=False)
    else:
        raise ValueError(f"model.mask.variant={variant!r} is unknown: use one of {VARIANTS}")
    return unit_max(m.clamp_min(0)).squeeze(1)


def apply_mask(frame: Tensor, mask: Tensor) -> Tensor:
    """m = x * mask: frame [B, 3, H, W] in [-1, 1], mask [B, H, W] in [0, 1]."""
    return frame * mask.unsqueeze(1)
