"""Encoder E(x, I_c) -> (mu_z, log sigma_z^2), the front of the visual network (paper Sec. 3.2).

Four strided 3x3 convs halve the frame four times (128 -> 8x8 at the paper's
scale, 64 -> 4x4 at the cpu scale) with widths w, 2w, 4w, 8w (w = 128 gives
the authors' 128-256-512-1024). The command's bag of words I_c is tiled over
the feature map after the second stage and joins it as extra channels, as the
authors' code did with its object/colour one-hots. Two linear heads give mu and
log-variance; z is drawn by reparameterisation.

``film=True`` (beyond the paper, off by default) also lets the command scale and
shift every channel after each of the four stages (FiLM, Perez et al. 2018):
h * (1 + gamma(I_c)) + beta(I_c), gamma and beta starting at zero. It was tried
because with the concatenation alone the cpu-scale policies ignore the command
(validation action error with another push command's words: 0.00300 vs 0.00296
rad^2); at one seed it did not help (docs/results/session6-film/). With TFA's L_where
on shifted frames it lets E find the named object, and scale=cpu turns it on
(docs/results/session10-where/).

``keypoints=True`` (beyond the paper; on at scale=cpu) also gives the mu/log-variance
heads each channel's expected (x, y) under a softmax over the first map after the
command joins (8 x 8 at the cpu scale): a spatial softmax (Levine et al. 2016). A
flattened map needs a linear weight per position to say where an object is, so with
few scenes it learns the train scenes' positions (session 9's probe); a keypoint is
one detector slid over the frame, whose position is read out the same everywhere.

Normalisation is BatchNorm by default (the paper's): the encoder sees every
frame of a batch of windows (B * T = 256 at the cpu scale), so its statistics
are stable. ``norm="group"`` swaps in GroupNorm for runs with tiny batches,
where BatchNorm's train/eval gap would hurt the closed-loop policy.

The small building blocks shared by E, G and D live here too.
"""

from __future__ import annotations

import math

import torch
from torch import nn

N_STAGES = 4  # stride-2 stages of E and D, upsampling stages of G


def feature_size(image_size: int) -> int:
    """Side of the smallest feature map: image_size / 2**N_STAGES (a clear error if not whole)."""
    if image_size % 2**N_STAGES or image_size < 2**N_STAGES:
        raise ValueError(
            f"model.image_size={image_size}: must be a multiple of {2**N_STAGES} "
            f"(E, G and D use {N_STAGES} stride-2 stages); use e.g. 32, 64 or 128"
        )
    return image_size // 2**N_STAGES


def norm2d(kind: str, channels: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "group":
        return nn.GroupNorm(math.gcd(channels, 8), channels)
    raise ValueError(f"model.norm={kind!r}: use 'batch' or 'group'")


def conv_block(
    cin: int, cout: int, kernel: int, stride: int, norm: str | None, act: nn.Module, transpose: bool = False
) -> nn.Sequential:
    """Conv (or deconv) -> norm -> activation. Padding 1: with kernel 3 or 4, stride 2 halves
    (a deconv with kernel 4 doubles) the map and stride 1 keeps it."""
    if kernel not in (3, 4):
        raise ValueError(f"conv_block: kernel {kernel} not supported (3 or 4)")
    conv_cls = nn.ConvTranspose2d if transpose else nn.Conv2d
    layers: list[nn.Module] = [conv_cls(cin, cout, kernel, stride, 1, bias=norm is None)]
    if norm is not None:
        layers.append(norm2d(norm, cout))
    layers.append(act)
    return nn.Sequential(*layers)


class ResidualBlock(nn.Module):
    """x + conv-norm-act-conv-norm(x), then the activation (He et al.)."""

    def __init__(self, channels: int, norm: str, act: nn.Module) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(channels, channels, 3, 1, 1, bias=False),
            norm2d(norm, channels),
            act,
            nn.Conv2d(channels, channels, 3, 1, 1, bias=False),
            norm2d(norm, channels),
        )
        self.act = act

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(x + self.body(x))


def tile(vector: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """[N, C] -> [N, C, h, w] matching ``like``'s spatial size: the command as feature-map channels."""
    return vector[:, :, None, None].expand(-1, -1, like.shape[2], like.shape[3])


def reparameterize(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """z = mu + sigma * eps, eps ~ N(0, I)."""
    return mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)


class Encoder(nn.Module):
    """E(x, I_c): x [N, 3, H, W] in [-1, 1], bow [N, V] -> (mu [N, d_z], logvar [N, d_z] or None).

    ``stochastic=False`` (no prior term, e.g. Just Encoder) drops the variance head: z = mu.
    ``res_blocks`` residual blocks follow each of the two deep stages (0 for cheap CPU runs).
    """

    def __init__(
        self,
        image_size: int,
        width: int,
        z_dim: int,
        vocab_size: int,
        norm: str = "batch",
        stochastic: bool = True,
        res_blocks: int = 1,
        film: bool = False,
        keypoints: bool = False,
    ) -> None:
        super().__init__()
        side = feature_size(image_size)
        act = nn.LeakyReLU(0.2)
        w = width
        self.low = nn.Sequential(conv_block(3, w, 3, 2, norm, act), conv_block(w, 2 * w, 3, 2, norm, act))
        self.high = nn.Sequential(
            conv_block(2 * w + vocab_size, 4 * w, 3, 2, norm, act),
            *(ResidualBlock(4 * w, norm, act) for _ in range(res_blocks)),
            conv_block(4 * w, 8 * w, 3, 2, norm, act),
            *(ResidualBlock(8 * w, norm, act) for _ in range(res_blocks)),
            nn.Flatten(),
        )
        # FiLM after each stage: low[0], low[1], and the last module of each of high's two stages
        self.film_after = {("low", 0): 0, ("low", 1): 1, ("high", res_blocks): 2, ("high", 2 * res_blocks + 1): 3}
        self.film = nn.ModuleList(FiLM(vocab_size, c) for c in (w, 2 * w, 4 * w, 8 * w)) if film else None
        # the spatial softmax reads the last module of high's first stage (the command is in it)
        self.keypoints_at = res_blocks
        self.keypoints = SpatialSoftmax() if keypoints else None
        flat = 8 * w * side * side + (2 * 4 * w if keypoints else 0)
        self.mu = nn.Linear(flat, z_dim)
        self.logvar = nn.Linear(flat, z_dim) if stochastic else None

    def forward(self, x: torch.Tensor, bow: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        h = x
        points = None
        for part in ("low", "high"):
            if part == "high":
                h = torch.cat([h, tile(bow, h)], dim=1)
            for i, layer in enumerate(getattr(self, part)):
                h = layer(h)
                if self.film is not None and (part, i) in self.film_after:
                    h = self.film[self.film_after[(part, i)]](h, bow)
                if self.keypoints is not None and part == "high" and i == self.keypoints_at:
                    points = self.keypoints(h)
        if points is not None:
            h = torch.cat([h, points], dim=1)
        return self.mu(h), (self.logvar(h) if self.logvar is not None else None)


class SpatialSoftmax(nn.Module):
    """[N, C, h, w] -> [N, 2C]: each channel's expected (x, y) in [-1, 1] under a softmax over its
    map, with one learnt temperature (Levine et al. 2016, "End-to-end training of deep visuomotor
    policies"). x is the column, y the row."""

    def __init__(self) -> None:
        super().__init__()
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        n, c, rows, cols = h.shape
        p = torch.softmax(h.flatten(2) / self.log_temperature.exp(), dim=-1).view(n, c, rows, cols)
        ys = torch.linspace(-1, 1, rows, device=h.device, dtype=h.dtype)
        xs = torch.linspace(-1, 1, cols, device=h.device, dtype=h.dtype)
        return torch.cat([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=1)


class FiLM(nn.Module):
    """h * (1 + gamma(I_c)) + beta(I_c) per channel; zero-initialised, so it starts as the identity."""

    def __init__(self, vocab_size: int, channels: int) -> None:
        super().__init__()
        self.linear = nn.Linear(vocab_size, 2 * channels)
        nn.init.zeros_(self.linear.weight)
        nn.init.zeros_(self.linear.bias)

    def forward(self, h: torch.Tensor, bow: torch.Tensor) -> torch.Tensor:
        gamma, beta = self.linear(bow).chunk(2, dim=-1)
        return h * (1 + gamma[:, :, None, None]) + beta[:, :, None, None]
