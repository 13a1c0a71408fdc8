"""core.cpu: the process settings every train.py run and rollout worker starts with."""

from __future__ import annotations

import torch

from tfa_lightning.core.cpu import cpu_settings


def test_cpu_settings_flush_denormals_and_set_threads():
    before = torch.get_num_threads()
    try:
        torch.set_flush_denormal(False)
        tiny = torch.tensor([1e-40], dtype=torch.float32)  # below float32's smallest normal (1.2e-38)
        assert float(tiny * 1.0) != 0.0  # a denormal, kept (and slow)
        cpu_settings(1)
        assert torch.get_num_threads() == 1
        assert float(torch.tensor([1e-40], dtype=torch.float32) * 1.0) == 0.0  # flushed to zero
        cpu_settings()  # None leaves the thread count as it is
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
        torch.set_flush_denormal(False)
