"""Generator G(z) -> (x', m'): one network, two images (paper Sec. 3.2).

A linear layer maps z to an 8w x s x s map (s = image_size / 16), four
stride-2 deconvolutions (BatchNorm + ReLU, as the supplementary figure says)
bring it back to the frame size, and a last 3x3 conv gives 6 channels through
tanh: the full frame x' (channels 0-2) and the masked frame m' (3-5). Without
the masked branch (``masked=False``, the w/o-TFA and VAE-without-masks
settings) it gives 3 channels and m' is None. As in the authors' code the
command map I_c can be concatenated midway (``vocab_size > 0``).

``broadcast=True`` (beyond the paper) starts instead from z tiled over an image/8 grid with two
coordinate channels, through two 3x3 convs (a spatial broadcast decoder, Watters et al. 2019; the
coordinates as in CoordConv, Liu et al. 2018, who showed deconvolutions fail to draw a square at
given coordinates): each cell computes its content from z and where it is, so a position held in z
becomes a bump in the map. On the oracle toy of ``docs/results/session11-generator/`` (z holds the
named 4 px square's centre and words, 64 x 64, 200 scenes, m term target-weighted) the peak of m'
lands 1.74 px from the target on new scenes with it, 3.09 px with the linear start (a fixed spot: 23;
with the uniform m term neither draws the square).
"""

from __future__ import annotations

import torch
from torch import nn

from tfa_lightning.models.encoder import conv_block, feature_size, norm2d, tile


def coordinate_grid(n: int, side: int, like: torch.Tensor) -> torch.Tensor:
    """[n, 2, side, side]: each cell's (row, column) in [-1, 1]."""
    r = torch.linspace(-1, 1, side, dtype=like.dtype, device=like.device)
    return torch.stack(torch.meshgrid(r, r, indexing="ij"))[None].expand(n, 2, side, side)


class Generator(nn.Module):
    def __init__(
        self, image_size: int, width: int, z_dim: int, vocab_size: int = 0, masked: bool = True, norm: str = "batch",
        broadcast: bool = False,
    ) -> None:
        super().__init__()
        self.side = feature_size(image_size)
        self.vocab_size = vocab_size
        self.masked = masked
        self.broadcast = broadcast
        w = width
        act = nn.ReLU()
        if broadcast:  # z and the coordinates at image/8, then one deconv to image/4
            self.start = nn.Sequential(conv_block(z_dim + 2, 8 * w, 3, 1, norm, act),
                                       conv_block(8 * w, 4 * w, 3, 1, norm, act))
            self.low = conv_block(4 * w, 2 * w, 4, 2, norm, act, transpose=True)
        else:  # the paper's: a linear map to image/16, then two deconvs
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
        n = z.shape[0]
        if self.broadcast:
            grid = coordinate_grid(n, 2 * self.side, z)
            h = self.low(self.start(torch.cat([tile(z, grid), grid], 1)))
        else:
            h = self.low(self.project_norm(self.project(z).view(n, -1, self.side, self.side)))
        if self.vocab_size:
            if bow is None:
                raise ValueError("this Generator was built with the command map (vocab_size > 0): pass bow")
            h = torch.cat([h, tile(bow, h)], dim=1)
        out = self.high(h)
        return (out[:, :3], out[:, 3:]) if self.masked else (out, None)
