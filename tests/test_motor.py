"""The motor network: carried-state stepping equals the full-sequence forward; the use_state option."""

import pytest
import torch

from tfa_lightning.models.motor import MotorNetwork

torch.set_num_threads(1)


def _net(**kw) -> MotorNetwork:
    torch.manual_seed(0)
    return MotorNetwork(z_dim=6, hidden=10, n_components=4, **kw).eval()


def test_step_by_step_equals_full_sequence():
    net = _net()
    z = torch.randn(3, 7, 6)
    full, full_state = net(z)
    state, steps = None, []
    for t in range(z.shape[1]):
        params, state = net.step(z[:, t], state)
        steps.append(params)
    for i, name in enumerate(full._fields):
        torch.testing.assert_close(torch.stack([p[i] for p in steps], dim=1), full[i], rtol=1e-5, atol=1e-6, msg=name)
    for (h1, c1), (h2, c2) in zip(state, full_state):
        torch.testing.assert_close(h1, h2)
        torch.testing.assert_close(c1, c2)


def test_state_is_carried_between_windows_and_matters():
    net = _net()
    z = torch.randn(2, 8, 6)
    full, _ = net(z)
    first, state = net(z[:, :4])
    second, _ = net(z[:, 4:], state)
    torch.testing.assert_close(second.mu, full.mu[:, 4:], rtol=1e-5, atol=1e-6)
    fresh, _ = net(z[:, 4:])  # from a zero state: a different prediction
    assert not torch.allclose(fresh.mu, full.mu[:, 4:], atol=1e-4)


def test_skip_connections_and_shapes():
    net = _net()
    assert [lstm.input_size for lstm in net.lstms] == [6, 16, 16]  # input, input + layer below, ...
    assert net.mdn.linear.in_features == 30  # all three hidden states feed the MDN
    params, state = net(torch.randn(2, 5, 6))
    assert params.mu.shape == (2, 5, 4, 8) and len(state) == 3


def test_z_dropout_only_in_training():
    net = _net()
    z = torch.randn(2, 5, 6)
    torch.testing.assert_close(net(z)[0].mu, net(z)[0].mu)
    net.train()
    assert not torch.allclose(net(z)[0].mu, net(z)[0].mu)


def test_use_state_needs_the_joint_state():
    net = _net(state_dim=8)
    z, joints = torch.randn(2, 5, 6), torch.randn(2, 5, 8)
    with pytest.raises(ValueError, match="use_state"):
        net(z)
    full, _ = net(z, joint_state=joints)
    params, _ = net.step(z[:, 0], None, joints[:, 0])
    torch.testing.assert_close(params.mu, full.mu[:, 0], rtol=1e-5, atol=1e-6)
    other, _ = net(z, joint_state=joints + 1)
    assert not torch.allclose(other.mu, full.mu)
