"""Mixture density network head (Bishop 1994) over the 8 next joint targets (paper Sec. 3.2, L_motor).

N_G isotropic Gaussians (one sigma per component, as the authors' code):
p(J) = sum_i alpha_i N(J; mu_i, sigma_i^2 I). Sigma is softplus(raw) plus a
floor, so the NLL stays finite when a component collapses on a target; the
NLL is a log-sum-exp over components. At run time the action is the mean of
the most probable component (``mode``), the component mean where the mixture's
density is highest (``peak``: the mixture's mode among its means), or a draw
(``sample``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

# How the run-time action is read from the mixture (model.action, eval.py action=): MDNParams' methods
ACTIONS = ("mode", "peak", "sample")


def check_action(rule: str, key: str = "model.action") -> str:
    """``rule`` if it is one of ACTIONS, else a clear error naming ``key``."""
    if rule not in ACTIONS:
        raise ValueError(f"{key}={rule!r}: use one of {ACTIONS} (mode: the most probable component's mean; peak: the "
                         "component mean of highest mixture density; sample: a draw)")
    return rule


class MDNParams(NamedTuple):
    log_alpha: torch.Tensor  # [..., K], log mixing probabilities (log-softmax)
    mu: torch.Tensor  # [..., K, D]
    sigma: torch.Tensor  # [..., K], one standard deviation per component

    def log_prob(self, target: torch.Tensor) -> torch.Tensor:
        """log p(target) [...] for target [..., D]."""
        d = self.mu.shape[-1]
        sq = (target.unsqueeze(-2) - self.mu).pow(2).sum(-1)  # [..., K]
        log_normal = -0.5 * sq / self.sigma.pow(2) - d * torch.log(self.sigma) - 0.5 * d * math.log(2 * math.pi)
        return torch.logsumexp(self.log_alpha + log_normal, dim=-1)

    def nll(self, target: torch.Tensor) -> torch.Tensor:
        """L_motor per element: -log sum_i alpha_i N(target; mu_i, sigma_i), shape [...]."""
        return -self.log_prob(target)

    def mode(self) -> torch.Tensor:
        """Mean of the most probable component, [..., D]."""
        best = self.log_alpha.argmax(-1)
        return _pick(self.mu, best)

    def peak(self) -> torch.Tensor:
        """The component mean where the whole mixture's density is highest, [..., D].

        Not always ``mode``'s: a narrow component can peak higher than a broader one of more weight, and
        components that lie together add up. On push (docs/results/session30-peak/), when the policy stalls
        the heaviest component sits on the arm's pose with a flat weight (0.25 against 0.20) and ``mode``
        takes it; ``peak`` ended those stalls but did not raise success on validation seeds.
        """
        k = self.mu.shape[-2]
        density = torch.stack([self.log_prob(self.mu[..., i, :]) for i in range(k)], dim=-1)  # [..., K]
        return _pick(self.mu, density.argmax(-1))

    def action(self, rule: str) -> torch.Tensor:
        """The action under ``rule`` (ACTIONS): ``mode()``, ``peak()`` or ``sample()``."""
        return getattr(self, check_action(rule))()

    def sample(self, generator: torch.Generator | None = None) -> torch.Tensor:
        """One draw from the mixture, [..., D]."""
        alpha = self.log_alpha.exp().reshape(-1, self.log_alpha.shape[-1])
        k = torch.multinomial(alpha, 1, generator=generator).view(self.log_alpha.shape[:-1])
        mean = _pick(self.mu, k)
        sd = self.sigma.gather(-1, k.unsqueeze(-1))
        eps = torch.randn(mean.shape, generator=generator, device=mean.device)
        return mean + sd * eps


def _pick(mu: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """mu[..., k, :] for an index tensor k [...]."""
    index = k[..., None, None].expand(*k.shape, 1, mu.shape[-1])
    return mu.gather(-2, index).squeeze(-2)


class MixtureDensityHead(nn.Module):
    """h [..., in_features] -> MDNParams with K = n_components Gaussians over out_dim values."""

    def __init__(self, in_features: int, out_dim: int, n_components: int, sigma_min: float = 1e-3) -> None:
        super().__init__()
        if n_components < 1 or sigma_min <= 0:
            raise ValueError(
                f"MDN needs mdn_components >= 1 and mdn_sigma_min > 0, got {n_components} and {sigma_min}"
            )
        self.out_dim = out_dim
        self.n_components = n_components
        self.sigma_min = sigma_min
        self.linear = nn.Linear(in_features, n_components * (out_dim + 2))

    def forward(self, h: torch.Tensor) -> MDNParams:
        k, d = self.n_components, self.out_dim
        out = self.linear(h)
        logits, mu, raw_sigma = out.split([k, k * d, k], dim=-1)
        return MDNParams(
            log_alpha=F.log_softmax(logits, dim=-1),
            mu=mu.unflatten(-1, (k, d)),
            sigma=F.softplus(raw_sigma) + self.sigma_min,
        )
