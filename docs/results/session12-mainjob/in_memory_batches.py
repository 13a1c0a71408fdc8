"""The policy's training batches decoded on access (a PNG per frame) vs held in memory (data.in_memory):
checks that the first batch is the same, then times ms per batch of 16 windows (the cpu scale's loader
settings), 40 batches per side per round, 4 rounds, the order alternating.

    python docs/results/session12-mainjob/in_memory_batches.py DATA MASKS
"""

import sys
import time

import torch

from tfa_lightning.lit.datamodule import EpisodeDataModule


def datamodule(data: str, masks: str, in_memory: bool) -> tuple[EpisodeDataModule, float]:
    t = time.perf_counter()
    dm = EpisodeDataModule(data, mode="windows", batch_size=16, window=16, subsample=1, mask_dir=masks,
                           target_offset=5, window_stride=4, in_memory=in_memory)
    dm.setup("fit")
    return dm, time.perf_counter() - t


def per_batch(dm: EpisodeDataModule, n: int = 40) -> float:
    batches = iter(dm.train_dataloader())
    next(batches)
    t = time.perf_counter()
    for _ in range(n):
        next(batches)
    return (time.perf_counter() - t) / n


def main() -> None:
    torch.set_num_threads(1)
    sides = {}
    for name, in_memory in (("disk", False), ("memory", True)):
        sides[name], took = datamodule(sys.argv[1], sys.argv[2], in_memory)
        print(f"{name}: setup {took:.2f} s")
    first = {}
    for name, dm in sides.items():
        torch.manual_seed(0)
        first[name] = next(iter(dm.train_dataloader()))
    same = all(torch.equal(first["disk"][k], first["memory"][k]) for k in first["disk"] if torch.is_tensor(first["disk"][k]))
    print("same first batch:", same)
    times: dict[str, list[float]] = {"disk": [], "memory": []}
    for r in range(4):
        for name in ("disk", "memory") if r % 2 == 0 else ("memory", "disk"):
            times[name].append(per_batch(sides[name]))
    print({k: [round(x * 1000, 1) for x in v] for k, v in times.items()}, "ms per batch")


if __name__ == "__main__":
    main()
