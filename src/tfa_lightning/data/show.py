"""Look at a demonstration: a contact sheet PNG and an mp4 of an episode folder.

    python -m tfa_lightning.data.show data/push_cpu/episode_060000 [--out PATH] [--frames 12]

writes PATH.png (a grid of frames with their step numbers, the command as
title) and PATH.mp4 (10 fps, upscaled so small frames stay visible); PATH
defaults to the episode's name in the current folder.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from tfa_lightning.core.figures import save_figure
from tfa_lightning.core.video import write_video
from tfa_lightning.data.episode import Episode, read_episode

VIDEO_SIZE = 256  # a multiple of 16, so ffmpeg keeps it as is


def contact_sheet(episode: Episode, path: Path, n_frames: int = 12, columns: int = 6) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.unique(np.linspace(0, episode.length - 1, min(n_frames, episode.length)).round().astype(int))
    rows = math.ceil(len(steps) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(1.8 * columns, 1.9 * rows + 0.5), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, t in zip(axes.flat, steps):
        ax.imshow(episode.frames[t], interpolation="nearest")
        ax.set_title(f"step {t}", fontsize=8)
    m = episode.meta
    fig.suptitle(f"{m['command']}  (seed {m['seed']}, {episode.length} steps, "
                 f"{'success' if m['success'] else 'failure'})", fontsize=10)
    return save_figure(fig, path)


def video(episode: Episode, path: Path, fps: int = 10) -> Path:
    return write_video(episode.frames, path, fps=fps, size=VIDEO_SIZE)


def main(argv: list[str] | None = None) -> tuple[Path, Path]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("episode", type=Path, help="an episode folder, e.g. data/push_cpu/episode_060000")
    parser.add_argument("--out", type=Path, default=None, help="output path without suffix (default: ./<episode>)")
    parser.add_argument("--frames", type=int, default=12, help="frames on the contact sheet")
    args = parser.parse_args(argv)
    episode = read_episode(args.episode)
    stem = args.out if args.out is not None else Path(episode.name)
    stem.parent.mkdir(parents=True, exist_ok=True)
    sheet = contact_sheet(episode, stem.with_suffix(".png"), args.frames)
    mp4 = video(episode, stem.with_suffix(".mp4"))
    print(f"wrote {sheet} and {mp4}")
    return sheet, mp4


if __name__ == "__main__":
    main()
