"""python docs/results/session32-dagger/label_stats.py DAGGER_DIR

What a DAgger folder (dagger.py) holds, by how the policy's episode ended: episodes, their mean length
(steps; 200 is the time limit) and how far the expert's label is from the joints measured at the step
(median over the episode's steps, then the mean over episodes; the per-step limit is JOINT_STEP_LIMIT, 0.18 rad).
"""

import json
import sys
from pathlib import Path

import numpy as np

from tfa_lightning.data.episode import read_episode


def main(root: Path) -> None:
    manifest = json.loads((root / "manifest.json").read_text())
    rows: dict[str, list[tuple[int, float]]] = {}
    for name in manifest["split"]["train"] + manifest["split"]["val"]:
        e = read_episode(root / name)
        gap = np.abs(e.actions[:, :7] - e.states[:, :7]).max(axis=1)
        outcome = "success" if e.meta["success"] else e.meta["failure"]
        rows.setdefault(outcome, []).append((e.length, float(np.median(gap))))
    print("| the policy's episode | episodes | mean length | label - joints, median (rad) |")
    print("|---|---|---|---|")
    for outcome, v in sorted(rows.items(), key=lambda kv: -len(kv[1])):
        a = np.array(v)
        print(f"| {outcome} | {len(v)} | {a[:, 0].mean():.0f} | {a[:, 1].mean():.3f} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
