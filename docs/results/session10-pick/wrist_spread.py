"""How far the expert's wrist target varies: the spread (std) of joint 7's action at the step where the
gripper closes, over a pick dataset's episodes.

    python docs/results/session10-pick/wrist_spread.py DATASET [DATASET ...]
"""

import sys
from pathlib import Path

import numpy as np

from tfa_lightning.data.episode import read_episode

for root in sys.argv[1:]:
    wrist = []
    for folder in sorted(Path(root).glob("episode_*")):
        actions = read_episode(folder, images=False).actions
        wrist.append(actions[int(np.argmax(actions[:, 7] < 0.5)), 6])
    print(f"{root}: the wrist joint as the gripper closes, std {np.std(wrist):.3f} rad over {len(wrist)} episodes")
