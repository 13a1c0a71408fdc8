"""Can E learn where the named object is from a few hundred scenes? The toy of tests/test_command_following.py
(two 4 px squares on a 64 x 64 frame, the command names one), E at the cpu sizes with a linear read-out
trained by L_where. Prints the median error in px on the train scenes and on 400 new ones, per variant.

    python docs/results/session10-where/locate_toy.py > docs/results/session10-where/locate_toy.md
"""

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests"))
from test_command_following import locate  # noqa: E402

torch.set_num_threads(1)
VARIANTS = [  # (train scenes, FiLM, keypoints, shift px)
    (200, False, False, 0), (200, True, False, 0), (200, False, True, 0), (200, True, True, 0),
    (200, False, False, 8), (200, True, False, 8), (200, False, True, 8), (200, True, True, 8),
    (2000, False, False, 0), (2000, True, True, 0),
]
print("| train scenes | FiLM | keypoints | where_shift (px) | train error (px) | new scenes error (px) |")
print("|---|---|---|---|---|---|")
for n, film, kp, shift in VARIANTS:
    train, new = locate(n, film=film, keypoints=kp, shift=shift)
    print(f"| {n} | {film} | {kp} | {shift} | {train:.2f} | {new:.2f} |", flush=True)
