"""How close a dataset's recorded targets come to its joint states: do demonstrations ever stand still?

    python docs/results/session27-wotfa/demo_still.py data/push_cpu data/push_cpu_dart

Per dataset: the steps whose arm targets are all within ``rollout.runner.STILL`` of the joints, the episodes
holding any, the longest run of them, and the median over episodes of the smallest gap (first and last 3
steps left out).
"""

import sys
from pathlib import Path

import numpy as np

from tfa_lightning.rollout.runner import STILL

for root in sys.argv[1:]:
    steps = still = runs = 0
    episodes, smallest = 0, []
    for d in sorted(Path(root).glob("episode_*")):
        gap = np.abs(np.load(d / "actions.npy")[:, :7] - np.load(d / "states.npy")[:, :7]).max(1)
        near = gap < STILL
        steps, still, episodes = steps + len(gap), still + int(near.sum()), episodes + bool(near.any())
        run = 0
        for x in near:
            run = run + 1 if x else 0
            runs = max(runs, run)
        smallest.append(gap[3:-3].min())
    print(f"{root}: {still} of {steps} steps within {STILL * 1000:.0f} mrad (in {episodes} of {len(smallest)} "
          f"episodes), longest run {runs}; median smallest gap {np.median(smallest) * 1000:.1f} mrad")
