"""Contact sheets of the disturbances and the held-out scene factors, as the policy sees them.

    python -m tfa_lightning.report.disturbance_sheets --out docs/img --size 64

writes ``disturb_visual_<size>.png`` (hands, the cover over the top part, the gorilla
walking, the hand over the target: frames from the step each strikes),
``disturb_physical_<size>.png`` (shift, take, slide: the frame before and the frames
after) and ``disturb_factors_<size>.png`` (the nominal scene and each factor). The
scripted expert acts; scenes are evaluation (test) seeds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tfa_lightning.core.commands import COMMANDS, Command, commands_for_task
from tfa_lightning.core.figures import save_figure
from tfa_lightning.core.seeds import eval_seed
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert
from tfa_lightning.sim.factors import FACTORS

PUSH, PICK = commands_for_task("push")[0], commands_for_task("pick")[0]
OFFSETS = (-1, 0, 2, 4, 7, 10)  # frames shown, relative to the step a disturbance strikes
# (row label, command, episode, disturbance config)
VISUAL = [
    ("hands (wave)", PUSH, 0, {"kinds": ["hands"], "cover_probability": 0.0, "move_probability": 0.0, "hands": [2, 2]}),
    ("hands (cover the top)", PICK, 1, {"kinds": ["hands"], "cover_probability": 1.0}),
    ("gorilla (walks)", PUSH, 2, {"kinds": ["gorilla"], "move_probability": 1.0}),
    ("occlude (over the target)", PICK, 3, {"kinds": ["occlude"], "occlude_steps": [8, 8]}),
]
PHYSICAL = [
    ("shift (pick)", PICK, 1, {"kinds": ["shift"], "trigger": "state"}),  # scenes where the moved target shows
    ("take (pick)", PICK, 1, {"kinds": ["take"], "trigger": "state"}),
    ("slide (push)", PUSH, 0, {"kinds": ["slide"], "trigger": "state"}),
]


def _seed(command: Command, episode: int) -> int:
    return eval_seed(0, COMMANDS.index(command), episode)


def expert_frames(command: Command, seed: int, size: int, disturbance: dict | None = None,
                  factors: list[str] | None = None) -> tuple[np.ndarray, dict]:
    """Every frame of one scripted-expert episode and its last info."""
    env = TabletopEnv(sim={"image_size": size, "factors": factors or []}, disturbance=disturbance)
    expert = ScriptedExpert(env)
    obs, info = env.reset(seed=seed, options={"command": command})
    expert.reset(command)
    frames = [obs]
    while True:
        obs, _, terminated, truncated, info = env.step(expert.act(obs))
        frames.append(obs)
        if terminated or truncated:
            break
    env.close()
    return np.stack(frames), info


def _grid(rows: list[tuple[str, list[tuple[str, np.ndarray]]]], title: str, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = max(len(r[1]) for r in rows)
    fig, axes = plt.subplots(len(rows), columns, figsize=(1.6 * columns, 1.75 * len(rows) + 0.4), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for (label, frames), line in zip(rows, axes):
        for ax, (caption, frame) in zip(line, frames):
            ax.imshow(frame, interpolation="nearest")
            ax.set_title(caption, fontsize=7)
        line[0].text(-0.08, 0.5, label, transform=line[0].transAxes, rotation=90, ha="right", va="center", fontsize=8)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path, dpi=110)


def disturbance_rows(cases, size: int) -> list[tuple[str, list[tuple[str, np.ndarray]]]]:
    rows = []
    for label, command, episode, disturbance in cases:
        frames, info = expert_frames(command, _seed(command, episode), size, disturbance)
        if not info["disturbances"]:
            raise RuntimeError(f"{label}: the disturbance never struck in scene {episode} of {command.sentence!r}")
        k = info["disturbances"][0]["step"]
        shown = [k + d for d in OFFSETS if 0 <= k + d < len(frames)]
        rows.append((label, [(f"step {t}" + (" (strikes)" if t == k else ""), frames[t]) for t in shown]))
    return rows


def factor_rows(size: int) -> list[tuple[str, list[tuple[str, np.ndarray]]]]:
    rows = []
    for command, episode in ((PUSH, 0), (PICK, 1)):
        first = [(name, expert_frames(command, _seed(command, episode), size, factors=[name] if name else [])[0][0])
                 for name in (None, *FACTORS)]
        rows.append((command.name, [(name or "nominal", frame) for name, frame in first]))
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="Contact sheets of the disturbances and scene factors.")
    parser.add_argument("--out", default="docs/img", help="folder for the PNGs (default docs/img)")
    parser.add_argument("--size", type=int, default=64, help="frame size in pixels (64: the cpu scale)")
    args = parser.parse_args(argv)
    out, s = Path(args.out), args.size
    paths = [
        _grid(disturbance_rows(VISUAL, s), f"visual disturbances ({s} x {s}, scripted expert)", out / f"disturb_visual_{s}.png"),
        _grid(disturbance_rows(PHYSICAL, s), f"physical disturbances ({s} x {s}, scripted expert, which does not replan)",
              out / f"disturb_physical_{s}.png"),
        _grid(factor_rows(s), f"held-out scene factors ({s} x {s}, first frame)", out / f"disturb_factors_{s}.png"),
    ]
    print("\n".join(map(str, paths)))


if __name__ == "__main__":
    main()
