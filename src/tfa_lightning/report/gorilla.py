"""The "disappearing gorilla" (the paper's Fig. 5): input frames, x' and m' over time.

With the generator reconnected at test time, x' (the full-frame reconstruction)
and m' (the masked one) show what the primary latent z holds: for a TFA policy
the hands and the gorilla of a visual disturbance vanish from both while the
target object stays. :func:`image_rows` draws any such rows of images (the
training callback's x, x', m, m' grid uses it too).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from tfa_lightning.core.figures import save_figure

DISTURBANCE_LABEL = 255  # segmentation label of disturbance bodies (hands, gorilla)


def image_rows(
    rows: Mapping[str, np.ndarray],
    path: str | Path,
    column_titles: Sequence[str] | None = None,
    highlight: Sequence[bool] | None = None,
    title: str | None = None,
) -> Path:
    """A PNG with one row per entry of ``rows`` (uint8 [N, H, W, 3] each, same N).

    ``highlight[j]`` draws column j's title in red (e.g. a disturbance in view).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(rows)
    n = {len(v) for v in rows.values()}
    if len(n) != 1:
        raise ValueError(f"all rows need the same number of images, got {dict((k, len(v)) for k, v in rows.items())}")
    n_cols = n.pop()
    fig, axes = plt.subplots(len(names), n_cols, figsize=(1.3 * n_cols + 0.8, 1.4 * len(names) + 0.4), squeeze=False)
    for i, name in enumerate(names):
        for j in range(n_cols):
            ax = axes[i, j]
            ax.imshow(rows[name][j], interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
            if i == 0 and column_titles is not None:
                red = highlight is not None and highlight[j]
                ax.set_title(column_titles[j], fontsize=8, color="red" if red else "black")
    if title:
        fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def pick_steps(length: int, n_columns: int, first_disturbance: int | None) -> np.ndarray:
    """Evenly spaced steps; from just before the first disturbance when there was one."""
    start = 0 if first_disturbance is None else max(0, min(first_disturbance - 2, length - 1))
    return np.unique(np.linspace(start, length - 1, num=min(n_columns, length - start)).round().astype(int))


def gorilla_figure(result, path: str | Path, n_columns: int = 8) -> Path:
    """Fig. 5 for one episode kept with frames and reconstructions (a ``rollout.runner.EpisodeResult`` of
    ``evaluate(keep_reconstructions=...)``: ``frames``, ``segs``, ``reconstructions``, ``disturbances``)."""
    if result.frames is None or result.reconstructions is None:
        raise ValueError(
            f"episode seed {result.seed} was run without frames or reconstructions; "
            "evaluate it with keep_reconstructions >= 1 and a policy that has a generator"
        )
    x_prime, m_prime = result.reconstructions
    fired = [d["step"] for d in result.disturbances]
    steps = pick_steps(len(result.frames), n_columns, min(fired) if fired else None)
    in_view = [bool(result.segs is not None and (result.segs[t] == DISTURBANCE_LABEL).any()) for t in steps]
    kinds = ", ".join(sorted({d["kind"] for d in result.disturbances})) or "none fired"
    rows = {"x": result.frames[steps], "x'": x_prime[steps]}
    if m_prime is not None:
        rows["m'"] = m_prime[steps]
    return image_rows(
        rows,
        path,
        column_titles=[f"t={t}" for t in steps],
        highlight=in_view,
        title=f"{result.command} (seed {result.seed}; disturbance: {kinds}; red = in view)",
    )
