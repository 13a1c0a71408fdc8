"""The teacher's validation figure (the paper's Fig. 3): frames, masked frames, the words it read."""

from __future__ import annotations

from pathlib import Path
from textwrap import fill

from torch import Tensor

from tfa_lightning.core.commands import CONTENT_INDEX, CONTENT_WORDS, words
from tfa_lightning.core.figures import save_figure
from tfa_lightning.core.images import unit_to_uint8
from tfa_lightning.models.attention_metrics import top_content


def top_words(word_logits: Tensor, top: int = 4) -> list[list[str]]:
    """The ``top`` object/colour words predicted for each frame, best first."""
    return [[CONTENT_WORDS[i] for i in row] for row in top_content(word_logits, CONTENT_INDEX, top)]


def plot_attention_examples(frames: Tensor, masked: Tensor, sentences: list[str], predicted: list[list[str]],
                            path: str | Path, columns: int = 8) -> Path:
    """Frames over their masked frames, the command on top, the top words below (green: in the command, red: not).

    ``frames``/``masked``: [N, 3, H, W] in [-1, 1]. Writes a PNG at ``path`` and returns it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(frames)
    cols = min(columns, n)
    blocks = -(-n // cols)
    # Per block of columns: a row of frames, a row of masked frames, a row for the words.
    fig, axes = plt.subplots(3 * blocks, cols, figsize=(1.9 * cols, 4.8 * blocks), squeeze=False,
                             gridspec_kw={"height_ratios": [1, 1, 0.5] * blocks})
    for ax in axes.flat:
        ax.axis("off")
    for i in range(n):
        r, c = 3 * (i // cols), i % cols
        axes[r, c].imshow(unit_to_uint8(frames[i]))
        axes[r, c].set_title(fill(sentences[i], 22), fontsize=7)
        axes[r + 1, c].imshow(unit_to_uint8(masked[i]))
        said = set(words(sentences[i]))
        for j, w in enumerate(predicted[i]):
            axes[r + 2, c].text(0.5, 1 - 0.24 * j, w, transform=axes[r + 2, c].transAxes, ha="center", va="top",
                                fontsize=8, color="green" if w in said else "red")
    return save_figure(fig, path)
