"""How well G rebuilds what E saw (issue 13), as numbers logged on validation windows.

- ``psnr``: x' against x, per frame, in dB on the [-1, 1] scale (peak-to-peak 2). Beside it the
  same for a *mean-frame baseline* (the mean of the frames compared): a G that only paints the
  average table and arm scores about that, so x' carries scene content only where it beats it.
- ``centroid_distance``: where m' puts its content against where m has it, in pixels. m = x * mask
  is 0 away from the teacher's mask, so |m| averaged over channels is a weight map that peaks on the
  named object; the distance between the centroids of the two maps' peaks (each map above half its
  own maximum, ``PEAK_FRACTION``) says whether G's masked branch places the target (the paper's
  mechanism: z must carry it). Only the peak counts: a faint haze that G leaves over the whole
  frame (|m'| ~ 0.05 on 4096 pixels outweighs a 16-pixel target) would otherwise pull any m' to the
  frame's centre, wherever it draws the target (until session 10 the whole |m'| was weighed: ~15 px
  whatever G drew). The baseline is every frame's distance to the mean centroid of the frames
  compared (a G that always paints the average spot).
- ``where_metrics``: the same question asked of E alone, for policies with L_where: how far the
  linear read-out of z (``LitPolicy.where``) is from the teacher's mask centroid, the target of
  L_where, in pixels, beside the same fixed-spot baseline. With both logged, an m' that misses the
  target tells whether z does not say where it is (E) or G does not draw it (issue 13).
"""

from __future__ import annotations

import torch
from torch import Tensor


def psnr(a: Tensor, b: Tensor, peak_to_peak: float = 2.0) -> Tensor:
    """PSNR [N] in dB of images a, b [N, C, H, W] (values in a range of ``peak_to_peak``)."""
    mse = (a - b).pow(2).flatten(1).mean(1).clamp_min(1e-10)
    return 10 * torch.log10(peak_to_peak**2 / mse)


def weighted_centroid(weights: Tensor) -> Tensor:
    """(row, column) [N, 2] in pixels of non-negative weight maps [N, H, W]; the frame's centre for an
    all-zero map."""
    n, h, w = weights.shape
    rows = torch.arange(h, dtype=weights.dtype, device=weights.device)
    cols = torch.arange(w, dtype=weights.dtype, device=weights.device)
    total = weights.flatten(1).sum(1)
    empty = total <= 0
    total = torch.where(empty, torch.ones_like(total), total)
    r = (weights.sum(2) * rows).sum(1) / total
    c = (weights.sum(1) * cols).sum(1) / total
    centre = torch.tensor([(h - 1) / 2, (w - 1) / 2], dtype=weights.dtype, device=weights.device)
    return torch.where(empty[:, None], centre, torch.stack([r, c], 1))


PEAK_FRACTION = 0.5  # a masked frame's content: where |m| is above this share of its frame's maximum


def content_centroid(m: Tensor, peak_fraction: float = PEAK_FRACTION) -> Tensor:
    """The centroid [N, 2] of a masked frame's content, m [N, C, H, W] in [-1, 1] (0 where masked out):
    of |m| (the channels' mean) above ``peak_fraction`` of its maximum, by how much it is above."""
    a = m.abs().mean(1)
    return weighted_centroid((a - peak_fraction * a.flatten(1).amax(1)[:, None, None]).clamp_min(0))


def reconstruction_metrics(x: Tensor, x_prime: Tensor, m: Tensor | None = None,
                           m_prime: Tensor | None = None) -> dict[str, Tensor]:
    """Means over the frames [N, C, H, W]: ``x_psnr`` and its ``x_psnr_mean_frame`` baseline and, with
    the masked branch, ``m_centroid_px`` and its ``m_centroid_px_mean`` baseline (see the module)."""
    out = {"x_psnr": psnr(x_prime, x).mean(),
           "x_psnr_mean_frame": psnr(x.mean(0, keepdim=True).expand_as(x), x).mean()}
    if m is not None and m_prime is not None:
        target = content_centroid(m)
        out["m_centroid_px"] = (content_centroid(m_prime) - target).norm(dim=1).median()
        out["m_centroid_px_mean"] = (target.mean(0, keepdim=True) - target).norm(dim=1).median()
    return out


def _half_extent(mask: Tensor) -> Tensor:
    """Pixels per unit of the [-1, 1] scale, per (row, column), of maps [N, H, W]."""
    h, w = mask.shape[-2:]
    return torch.tensor([(h - 1) / 2, (w - 1) / 2], dtype=mask.dtype, device=mask.device)


def unit_centroid(mask: Tensor) -> Tensor:
    """The centroid (row, column) [N, 2] of weight maps [N, H, W] on the [-1, 1] scale of the frame:
    what L_where's read-out of z is trained to say (``lit.policy.where_loss``)."""
    return weighted_centroid(mask) / _half_extent(mask) - 1


def where_metrics(where: Tensor, mask: Tensor) -> dict[str, Tensor]:
    """``where_px``: the median distance in pixels between the read-out ``where`` [N, 2] (on the scale of
    ``unit_centroid``) and the centroid of the teacher's masks [N, H, W]; ``where_px_mean``: the same for
    the mean centroid of the frames (a fixed spot)."""
    target = unit_centroid(mask)
    px = _half_extent(mask)
    return {"where_px": ((where - target) * px).norm(dim=1).median(),
            "where_px_mean": ((target.mean(0, keepdim=True) - target) * px).norm(dim=1).median()}
