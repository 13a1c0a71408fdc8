"""The mixture density head: its NLL against torch.distributions, mode, sampling and the sigma floor."""

import math

import pytest
import torch
from torch import distributions as D

from tfa_lightning.models.mdn import MDNParams, MixtureDensityHead

torch.set_num_threads(1)


def _reference(params: MDNParams) -> D.MixtureSameFamily:
    """The same mixture built by torch.distributions: isotropic components, one sigma each."""
    scale = params.sigma.unsqueeze(-1).expand_as(params.mu)
    return D.MixtureSameFamily(D.Categorical(logits=params.log_alpha), D.Independent(D.Normal(params.mu, scale), 1))


def test_nll_matches_mixture_same_family():
    torch.manual_seed(0)
    head = MixtureDensityHead(in_features=12, out_dim=8, n_components=5)
    params = head(torch.randn(3, 4, 12))
    target = torch.randn(3, 4, 8)
    assert params.mu.shape == (3, 4, 5, 8) and params.sigma.shape == (3, 4, 5)
    torch.testing.assert_close(params.nll(target), -_reference(params).log_prob(target), rtol=1e-5, atol=1e-5)


def test_nll_is_finite_far_from_every_component_and_at_the_sigma_floor():
    torch.manual_seed(1)
    head = MixtureDensityHead(in_features=4, out_dim=8, n_components=3, sigma_min=1e-3)
    with torch.no_grad():
        head.linear.bias[-3:] = -1e4  # softplus -> 0: every sigma sits on the floor
    h = torch.randn(2, 4, requires_grad=True)
    params = head(h)
    assert torch.allclose(params.sigma, torch.full_like(params.sigma, 1e-3))
    nll = params.nll(torch.full((2, 8), 50.0))  # naive sum of exp(log N) would underflow to log(0)
    assert torch.isfinite(nll).all() and (nll > 1e6).all()
    nll.sum().backward()
    assert torch.isfinite(h.grad).all()
    # at the floor and on the mean, the NLL is the Gaussian's normaliser of the best component
    on_mean = params.nll(params.mode())
    best_log_alpha = params.log_alpha.max(-1).values
    expected = -best_log_alpha + 8 * math.log(1e-3) + 4 * math.log(2 * math.pi)
    torch.testing.assert_close(on_mean, expected, rtol=1e-4, atol=1e-3)


def test_mode_is_the_mean_of_the_most_probable_component():
    mu = torch.arange(3 * 2, dtype=torch.float32).view(1, 3, 2)
    params = MDNParams(torch.log(torch.tensor([[0.2, 0.7, 0.1]])), mu, torch.ones(1, 3))
    torch.testing.assert_close(params.mode(), torch.tensor([[2.0, 3.0]]))


def test_peak_is_the_component_mean_of_highest_mixture_density():
    """A narrow component of less weight peaks above a broad one; two close components add up; the
    bad rule name is a clear error."""
    mu = torch.tensor([[[0.0, 0.0], [5.0, 5.0], [-5.0, -5.0], [-5.1, -5.0]]])
    weights = torch.tensor([[0.40, 0.30, 0.15, 0.15]])
    params = MDNParams(weights.log(), mu, torch.tensor([[1.0, 0.1, 0.3, 0.3]]))
    torch.testing.assert_close(params.mode(), torch.tensor([[0.0, 0.0]]))  # the most weight, broad
    torch.testing.assert_close(params.peak(), torch.tensor([[5.0, 5.0]]))  # 0.3 / 0.1^2 > 0.4 / 1^2
    # without the narrow one: each of the two close components alone peaks below the broad 0.4, together above
    sigma = torch.tensor([[1.0, 10.0, 0.7, 0.7]])
    params = MDNParams(weights.log(), mu, sigma)
    alone = MDNParams(weights[:, [0, 2]].log(), mu[:, [0, 2]], sigma[:, [0, 2]])
    torch.testing.assert_close(alone.peak(), torch.tensor([[0.0, 0.0]]))
    assert params.peak()[0, 0].item() <= -5.0 and params.peak()[0, 1].item() == -5.0
    torch.testing.assert_close(params.action("peak"), params.peak())
    torch.testing.assert_close(params.action("mode"), params.mode())
    with pytest.raises(ValueError, match="model.action='top'.*peak"):
        params.action("top")


def test_sample_follows_the_mixture():
    # two far-apart components with weights 0.25 / 0.75 and small sigma
    mu = torch.tensor([[-10.0] * 8, [10.0] * 8]).expand(4000, 2, 8)
    log_alpha = torch.log(torch.tensor([0.25, 0.75])).expand(4000, 2)
    params = MDNParams(log_alpha, mu, torch.full((4000, 2), 0.5))
    draws = params.sample(torch.Generator().manual_seed(0))
    assert draws.shape == (4000, 8)
    right = (draws[:, 0] > 0).float().mean().item()
    assert abs(right - 0.75) < 0.03
    assert abs((draws[draws[:, 0] > 0] - 10).std().item() - 0.5) < 0.05
