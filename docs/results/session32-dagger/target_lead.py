"""python docs/results/session32-dagger/target_lead.py DEMOS DAGGER_DIR [--offset 5]

How far ahead of the arm the policy's training target is, in demonstrations and in DAgger episodes: the
target of frame t is the action recorded ``offset`` steps later (data.target_offset, 5 at the cpu
experiment); the lead is its largest joint distance from the joints measured at t. The demos' label leads
the arm along the expert's plan; a DAgger label is the expert's point 1.5 of its steps ahead of the
policy's pose at t + offset, so where the policy moves slowly (a stall) the lead could shrink: the
question this answers is whether the two kinds of target disagree in size (session 32: they do not).
"""

import argparse
import json
from pathlib import Path

import numpy as np

from tfa_lightning.data.episode import read_episode


def leads(root: Path, offset: int) -> dict[str, np.ndarray]:
    manifest = json.loads((root / "manifest.json").read_text())
    out: dict[str, list[float]] = {}
    for name in manifest["split"]["train"]:
        e = read_episode(root / name)
        t = np.arange(e.length)
        lead = np.abs(e.actions[np.minimum(t + offset, e.length - 1), :7] - e.states[t, :7]).max(axis=1)
        key = "success" if e.meta.get("success", True) else "failed"
        out.setdefault(key, []).extend(lead.tolist())
    return {k: np.asarray(v) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("demos", type=Path)
    ap.add_argument("dagger", type=Path)
    ap.add_argument("--offset", type=int, default=5)
    a = ap.parse_args()
    print("| episodes (train split) | steps | lead, median (rad) | quartiles | share < 0.05 rad |")
    print("|---|---|---|---|---|")
    for label, root in (("demonstrations", a.demos), ("DAgger", a.dagger)):
        for key, v in leads(root, a.offset).items():
            q1, q2, q3 = np.percentile(v, [25, 50, 75])
            print(f"| {label}, {key} | {len(v)} | {q2:.3f} | {q1:.3f}-{q3:.3f} | {(v < 0.05).mean():.2f} |")


if __name__ == "__main__":
    main()
