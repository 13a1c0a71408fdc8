"""How well an attention map and its words do, as numbers (the teacher's validation and the report).

- ``attention_on_target``: the share of attention mass on the target object's
  pixels (simulator segmentation, evaluation only). Each region's probability
  is spread evenly over the pixels it covers (nearest resize, mass preserving),
  so a perfect attention on regions filled by the object scores 1; a bilinear
  resize would leak a region's mass into its neighbours and cap the score.
  The same-run baseline is a uniform map, whose score is the target's pixel share.
- ``word_retrieval``: whether the command's object and colour words are the
  teacher's top predictions among the object and colour words: its top n for a
  command of n such words ("red bowl": 2, "black and white qr box": 5), so a
  hedge that names two objects ("white plate red bowl" for either) fails
  (``top=4`` gives the looser top-4 test of earlier versions).
  Words shared by many commands ("push", "the", "from", ...) are left out:
  they say nothing about where the teacher looked. Which words count is the
  caller's ``content_index`` (``core.commands.CONTENT_INDEX``): models know no vocabulary.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor

from tfa_lightning.models.mask import attention_grid


def attention_on_target(p: Tensor, grid: tuple[int, int], target_mask: Tensor) -> Tensor:
    """Share [B] of attention mass on target pixels; NaN for frames where the target is not visible."""
    size = tuple(target_mask.shape[-2:])
    a = F.interpolate(attention_grid(p.float(), grid), size=size, mode="nearest").squeeze(1)
    a = a / a.sum(dim=(1, 2), keepdim=True)
    share = (a * target_mask).sum(dim=(1, 2))
    return torch.where(target_mask.flatten(1).any(1), share, torch.full_like(share, float("nan")))


def mask_share(mask: Tensor, where: Tensor) -> Tensor:
    """Share [B] of each mask's [B, H, W] mass on ``where``'s pixels; NaN where ``where`` is empty
    (the mask the policy sees, resized and smoothed, as ``attention_on_target`` is for p)."""
    where = where.float()
    share = (mask * where).flatten(1).sum(1) / mask.flatten(1).sum(1).clamp_min(1e-8)
    return torch.where((where.flatten(1) > 0).any(1), share, torch.full_like(share, float("nan")))


def uniform_on_target(target_mask: Tensor) -> Tensor:
    """The uniform map's score [B]: the target's pixel share (NaN where the target is not visible)."""
    share = target_mask.float().mean(dim=(1, 2))
    return torch.where(share > 0, share, torch.full_like(share, float("nan")))


def word_retrieval(word_logits: Tensor, bow: Tensor, content_index: Sequence[int], top: int = 0) -> Tensor:
    """[B] bool: all the command's content words rank in the top max(top, their number) of the content words."""
    idx = torch.as_tensor(content_index, device=word_logits.device)
    scores, wanted = word_logits[:, idx], bow[:, idx] > 0.5
    order = scores.argsort(dim=1, descending=True)
    rank = torch.empty_like(order).scatter_(1, order, torch.arange(order.shape[1], device=order.device).expand_as(order))
    k = wanted.sum(1, keepdim=True).clamp_min(top)
    return ((rank < k) | ~wanted).all(1)


def top_content(word_logits: Tensor, content_index: Sequence[int], top: int = 4) -> list[list[int]]:
    """Per frame, the positions in ``content_index`` of the ``top`` best-scored content words, best first."""
    scores = word_logits[:, torch.as_tensor(content_index, device=word_logits.device)]
    return scores.topk(top, dim=1).indices.tolist()
