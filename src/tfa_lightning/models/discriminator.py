"""Discriminator D: classifies object and colour of real frames, "fake" for generated ones (Sec. 3.2).

Strided 4x4 convolutions (widths w, 2w, 4w, 8w, with ``res_blocks`` residual
blocks after each of the two deep stages) are shared by full and masked inputs; each kind of input has
its own final linear head giving object logits (|s| + 1) and colour logits
(|c| + 1), the last index being the fake class (``tfa_lightning.core.commands``).
The last conv features f_D feed the feature-matching loss L_fea. The first
layer has no normalisation (DCGAN practice: the input statistics stay visible).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import nn

from tfa_lightning.models.encoder import ResidualBlock, conv_block, feature_size

KINDS = ("full", "masked")


class DiscriminatorOutput(NamedTuple):
    object_logits: torch.Tensor  # [N, n_objects + 1]
    colour_logits: torch.Tensor  # [N, n_colours + 1]
    features: torch.Tensor  # f_D, [N, 8w, s, s]


class Discriminator(nn.Module):
    def __init__(
        self,
        image_size: int,
        width: int,
        n_objects: int,
        n_colours: int,
        masked: bool = True,
        norm: str = "batch",
        res_blocks: int = 1,
    ) -> None:
        super().__init__()
        side = feature_size(image_size)
        w = width
        act = nn.LeakyReLU(0.2)
        self.n_objects = n_objects
        self.trunk = nn.Sequential(
            conv_block(3, w, 4, 2, None, act),
            conv_block(w, 2 * w, 4, 2, norm, act),
            conv_block(2 * w, 4 * w, 4, 2, norm, act),
            *(ResidualBlock(4 * w, norm, act) for _ in range(res_blocks)),
            conv_block(4 * w, 8 * w, 4, 2, norm, act),
            *(ResidualBlock(8 * w, norm, act) for _ in range(res_blocks)),
        )
        kinds = KINDS if masked else KINDS[:1]
        self.heads = nn.ModuleDict({k: nn.Linear(8 * w * side * side, n_objects + 1 + n_colours + 1) for k in kinds})

    def forward(self, image: torch.Tensor, kind: str = "full") -> DiscriminatorOutput:
        """image [N, 3, H, W] in [-1, 1]; kind "full" (x or x') or "masked" (m or m')."""
        if kind not in self.heads:
            raise ValueError(f"Discriminator has heads {list(self.heads)}, not {kind!r}")
        features = self.trunk(image)
        logits = self.heads[kind](features.flatten(1))
        split = self.n_objects + 1
        return DiscriminatorOutput(logits[:, :split], logits[:, split:], features)
