"""core.cpu: the process settings every train.py run and rollout worker starts with."""

from __future__ import annotations

import resource

import torch

from tfa_lightning.core.cpu import cpu_settings, hold_freed_memory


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


def test_freed_tensors_come_back_without_page_faults():
    """After cpu_settings, a step's large tensors reuse the heap: allocating and filling 16 MB twenty times
    costs almost no minor page faults (handed back to the system, it would cost ~4,000 per 16 MB)."""
    cpu_settings()
    assert hold_freed_memory()  # glibc here
    torch.ones(4 << 20).sum()  # the heap grows once
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(20):
        torch.ones(4 << 20).sum()  # 16 MB written, then freed
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    assert faults < 2000, f"{faults} minor page faults for 20 x 16 MB"
