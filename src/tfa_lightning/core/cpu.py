"""How a process of ours sets up torch on the CPU: threads, denormal floats flushed to zero, freed memory kept.

Flushing denormals matters for speed, not results: as a policy trains, some of its weights and
gradients reach magnitudes below 1e-38, and x86 CPUs compute with such numbers many times slower.
Measured on the main job's own epoch-14 checkpoint (one thread, a real batch, forward and backward of
D and G): 1.18-1.45 s a step against 0.86-0.87 s with flushing, and 0.77-0.95 s for fresh weights
either way; the main job's epochs slowed from 2.9 to 1.4 it/s as it trained. On a GPU this is a no-op.

Freed memory is kept (glibc's ``mallopt``): by default glibc hands large freed blocks back to the
system, and each step's tensors then come back as fresh pages the kernel must zero. The task=all
teacher spent a third of its CPU time in the kernel that way; held, its step went from 1.81-1.85 s to
1.16-1.24 s (``benchmarks/probe_malloc.py``, sides alternated, docs/STATUS.md). Elsewhere than glibc,
nothing is changed.
"""

from __future__ import annotations

import ctypes
import ctypes.util

import torch

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
HELD_BYTES = 1 << 30  # freed blocks below this stay in the heap; a trimmed top only above it


def cpu_settings(threads: int | None = None) -> None:
    """``threads`` intra-op threads (None: leave as is) and denormals flushed to zero, in this process."""
    if threads is not None:
        torch.set_num_threads(int(threads))
    torch.set_flush_denormal(True)
    hold_freed_memory()


def hold_freed_memory() -> bool:
    """Keep freed blocks in this process's heap instead of handing them back to the system (glibc only;
    True if set)."""
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt if name else None
    except (OSError, AttributeError):  # not glibc: musl, macOS, Windows
        mallopt = None
    if mallopt is None:
        return False
    return all(mallopt(param, HELD_BYTES) == 1 for param in (_M_MMAP_THRESHOLD, _M_TRIM_THRESHOLD))
