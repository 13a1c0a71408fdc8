"""core.cpu: the process settings every train.py run and rollout worker starts with."""

from __future__ import annotations

import resource
import subprocess
import sys

import pytest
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


_ALLOC = """
import resource, sys, torch
from tfa_lightning.core.cpu import cpu_settings
cpu_settings(1, hold_memory=sys.argv[1] == "held")
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):  # warm-up: the heap grows to the step's peak once
    x = torch.ones(16 << 20); y = x * 2; del x, y  # 64 MB each, over glibc's largest mmap threshold (32 MB)
steps = []
for _ in range(21):
    before = faults()
    x = torch.ones(16 << 20); y = x * 2; del x, y
    steps.append(faults() - before)
print(sorted(steps)[10])  # the median step: a machine that pages out idle memory (DAMON) adds a few faulty steps
"""


def _faults_per_step(mode: str) -> float:
    out = subprocess.run([sys.executable, "-c", _ALLOC, mode], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return float(out.stdout.split()[-1])


def test_held_memory_takes_no_page_faults_for_a_steps_large_tensors():
    """A fresh process (mallopt acts on the whole process) making the same two 64 MB tensors each step:
    by default every step gets them as fresh pages from the kernel (one fault per 4 KB page); held,
    the freed blocks are reused and the steps take (almost) no faults. Per-step medians: under load, a
    kernel that pages out cold memory (DAMON reclaim, on this project's machines) faults some held steps
    too (a mean of 7.5% of the pages, measured with two training runs beside the tests)."""
    if not hold_freed_memory():  # in this process too: harmless, and tells whether the C library is glibc
        pytest.skip("not glibc: mallopt is not there")
    pages = 2 * (64 << 20) // resource.getpagesize()
    default, held = _faults_per_step("default"), _faults_per_step("held")
    assert default > 0.5 * pages, (default, pages)  # the cost the setting removes is real here
    assert held < 0.02 * pages, (held, pages)
