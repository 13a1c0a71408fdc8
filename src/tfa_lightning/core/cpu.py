"""How a process of ours sets up torch on the CPU: threads, denormal floats flushed to zero, and
freed memory held in the heap.

Flushing denormals matters for speed, not results: as a policy trains, some of its weights and
gradients reach magnitudes below 1e-38, and x86 CPUs compute with such numbers many times slower.
Measured on the main job's own epoch-14 checkpoint (one thread, a real batch, forward and backward of
D and G): 1.18-1.45 s a step against 0.86-0.87 s with flushing, and 0.77-0.95 s for fresh weights
either way; the main job's epochs slowed from 2.9 to 1.4 it/s as it trained. On a GPU this is a no-op.

Holding freed memory matters for speed too: glibc serves blocks over its mmap threshold (at most
32 MB, however it adapts) straight from the kernel and hands them back on free, so every step's large
tensors (the teacher's attention over 1024 regions for 10 queries) come back as fresh zeroed pages, one
page fault per 4 KB. The task=all teacher spent a third of its time in the kernel (1041 s system
against 2245 s user); held, its step went from 1.81-1.85 s to 1.16-1.24 s
(``benchmarks/probe_malloc.py``), and the whole run took 17 minutes against 32 (which shared the
machine with tests for 8 of them). The policy's step neither gains nor loses (0.38-0.43 s against
0.38-0.40 s). The price: the heap stays at its peak size until the process ends (the task=all
teacher: 2.55 GB against 1.85 GB).
"""

from __future__ import annotations

import ctypes
import ctypes.util

import torch

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
_HELD = 1 << 30  # bytes: blocks under 1 GB come from (and go back to) the heap, which is never trimmed


def hold_freed_memory() -> bool:
    """Keep freed blocks under 1 GB in this process's heap for reuse (glibc ``mallopt``) instead of
    returning them to the kernel. False, and nothing changed, where the C library is not glibc."""
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c")).mallopt
    except (OSError, AttributeError, TypeError):  # no mallopt: not glibc (macOS, Windows, musl's stub aside)
        return False
    return all(mallopt(param, _HELD) == 1 for param in (_M_MMAP_THRESHOLD, _M_TRIM_THRESHOLD))


def cpu_settings(threads: int | None = None, hold_memory: bool = True) -> None:
    """``threads`` intra-op threads (None: leave as is), denormals flushed to zero and (``hold_memory``)
    freed memory held in the heap, in this process and the workers it forks later."""
    if threads is not None:
        torch.set_num_threads(int(threads))
    torch.set_flush_denormal(True)
    if hold_memory:
        hold_freed_memory()
