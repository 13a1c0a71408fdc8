"""Generator G(z) -> (x', m'): one network, two images (paper Sec. 3.2).

A linear layer maps z to an 8w x s x s map (s = image_size / 16), four
stride-2 deconvolutions (BatchNorm + ReLU, as the supplementary figure says)
bring it back to the frame size, and a last 3x3 conv gives 6 channels through
tanh: the full frame x' (channels 0-2) and the masked frame m' (3-5). Without
the masked branch (``masked=False``, the w/o-TFA and VAE-without-masks
settings) it gives 3 channels and m' is None. As in the authors' code the
command map I_c can be concatenated midway (``vocab_size > 0``).
"""

from __future__ import annotations

import torch
from torch import nn

from tfa_lightning.models.encoder import conv_block, feature_size, norm2d, tile


class Generator(nn.Module):
    def __init__(
        self, image_size: int, width: int, z_dim: int, vocab_size: int = 0, masked: bool = True, norm: str = "batch"
    ) -> None:
        super().__init__()
        self.side = feature_size(image_size)
        self.vocab_size = vocab_size
        self.masked = masked
        w = width
        act = nn.ReLU()
        self.project = nn.Linear(z_dim, 8 * w * self.side * self.side, bias=False)
        self.project_norm = nn.Sequential(norm2d(norm, 8 * w), act)
        self.low = nn.Sequential(
            conv_block(8 * w, 4 * w, 4, 2, norm, act, transpose=True),
            conv_block(4 * w, 2 * w, 4, 2, norm, act, transpose=True),
        )
        self.high = nn.Sequential(
            conv_block(2 * w + vocab_size, w, 4, 2, norm, act, transpose=True),
            conv_block(w, w, 4, 2, norm, act, transpose=True),
            nn.Conv2d(w, 6 if masked else 3, 3, 1, 1),
            nn.Tanh(),
        )

    def forward(self, z: torch.Tensor, bow: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """z [N, d_z] (and bow [N, V] when built with a vocabulary) -> (x' [N,3,H,W], m' [N,3,H,W] or None)."""
        h = self.project(z).view(z.shape[0], -1, self.side, self.side)
        h = self.low(self.project_norm(h))
        if self.vocab_size:
            if bow is None:
                raise ValueError("this Generator was built with the command map (vocab_size > 0): pass bow")
            h = torch.cat([h, tile(bow, h)], dim=1)
        out = self.high(h)
        return (out[:, :3], out[:, 3:]) if self.masked else (out, None)
