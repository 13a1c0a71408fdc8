"""How a process of ours sets up torch on the CPU: threads, and denormal floats flushed to zero.

Flushing denormals matters for speed, not results: as a policy trains, some of its weights and
gradients reach magnitudes below 1e-38, and x86 CPUs compute with such numbers many times slower.
Measured on the main job's own epoch-14 checkpoint (one thread, a real batch, forward and backward of
D and G): 1.18-1.45 s a step against 0.86-0.87 s with flushing, and 0.77-0.95 s for fresh weights
either way; the main job's epochs slowed from 2.9 to 1.4 it/s as it trained. On a GPU this is a no-op.
"""

from __future__ import annotations

import torch


def cpu_settings(threads: int | None = None) -> None:
    """``threads`` intra-op threads (None: leave as is) and denormals flushed to zero, in this process."""
    if threads is not None:
        torch.set_num_threads(int(threads))
    torch.set_flush_denormal(True)
