"""How well the teacher attends, in numbers and in pictures (the paper's Fig. 3 and supplementary figure).

- ``attention_on_target``: the share of attention mass on the target object's
  pixels (simulator segmentation, evaluation only). Each region's probability
  is spread evenly over the pixels it covers (nearest resize, mass preserving),
  so a perfect attention on regions filled by the object scores 1; a bilinear
  resize would leak a region's mass into its neighbours and cap the score.
  The same-run baseline is a uniform map, whose score is the target's pixel share.
- ``word_retrieval``: whether the command's object and colour words are the
  teacher's top predictions among the object and colour words (the top 4, or
  as many as the command has when it has more: "black and white qr box" has 5).
  Words shared by many commands ("push", "the", "from", ...) are left out:
  they say nothing about where the teacher looked.
"""

from __future__ import annotations

from pathlib import Path
from textwrap import fill

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from tfa_lightning.models.mask import attention_grid
from tfa_lightning.sim.commands import COMMANDS, VOCAB, WORD_INDEX, words
from tfa_lightning.report.figures import save_figure

# Object and colour words, in VOCAB order.
CONTENT_WORDS: tuple[str, ...] = tuple(
    w for w in VOCAB if any(w in words(c.object) + words(c.colour) for c in COMMANDS)
)
_CONTENT_INDEX = torch.tensor([WORD_INDEX[w] for w in CONTENT_WORDS])


def attention_on_target(p: Tensor, grid: tuple[int, int], target_mask: Tensor) -> Tensor:
    """Share [B] of attention mass on target pixels; NaN for frames where the target is not visible."""
    size = tuple(target_mask.shape[-2:])
    a = F.interpolate(attention_grid(p.float(), grid), size=size, mode="nearest").squeeze(1)
    a = a / a.sum(dim=(1, 2), keepdim=True)
    share = (a * target_mask).sum(dim=(1, 2))
    return torch.where(target_mask.flatten(1).any(1), share, torch.full_like(share, float("nan")))


def uniform_on_target(target_mask: Tensor) -> Tensor:
    """The uniform map's score [B]: the target's pixel share (NaN where the target is not visible)."""
    share = target_mask.float().mean(dim=(1, 2))
    return torch.where(share > 0, share, torch.full_like(share, float("nan")))


def word_retrieval(word_logits: Tensor, bow: Tensor, top: int = 4) -> Tensor:
    """[B] bool: all the command's object and colour words rank in the top max(top, their number)."""
    idx = _CONTENT_INDEX.to(word_logits.device)
    scores, wanted = word_logits[:, idx], bow[:, idx] > 0.5
    order = scores.argsort(dim=1, descending=True)
    rank = torch.empty_like(order).scatter_(1, order, torch.arange(order.shape[1], device=order.device).expand_as(order))
    k = wanted.sum(1, keepdim=True).clamp_min(top)
    return ((rank < k) | ~wanted).all(1)


def top_words(word_logits: Tensor, top: int = 4) -> list[list[str]]:
    """The ``top`` object/colour words predicted for each frame, best first."""
    scores = word_logits[:, _CONTENT_INDEX.to(word_logits.device)]
    return [[CONTENT_WORDS[i] for i in row] for row in scores.topk(top, dim=1).indices.tolist()]


def _to_image(x: Tensor) -> np.ndarray:
    """[3, H, W] in [-1, 1] -> uint8 [H, W, 3]."""
    return ((x.detach().float().cpu().clamp(-1, 1) + 1) * 127.5).round().byte().permute(1, 2, 0).numpy()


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
        axes[r, c].imshow(_to_image(frames[i]))
        axes[r, c].set_title(fill(sentences[i], 22), fontsize=7)
        axes[r + 1, c].imshow(_to_image(masked[i]))
        said = set(words(sentences[i]))
        for j, w in enumerate(predicted[i]):
            axes[r + 2, c].text(0.5, 1 - 0.24 * j, w, transform=axes[r + 2, c].transAxes, ha="center", va="top",
                                fontsize=8, color="green" if w in said else "red")
    return save_figure(fig, path)


@torch.no_grad()
def per_object(teacher_ckpt: str | Path, root: str | Path, subsample: int = 3) -> dict[str, dict[str, float]]:
    """Attention on target and word retrieval of a teacher on the validation frames of ``root``, per target object."""
    from tfa_lightning.data.datamodule import EpisodeDataModule
    from tfa_lightning.lit.teacher import load_teacher
    from tfa_lightning.sim.commands import OBJECT_CLASSES

    teacher = load_teacher(teacher_ckpt)
    dm = EpisodeDataModule(root, mode="frames", batch_size=64, subsample=subsample)
    dm.setup()
    sums: dict[str, dict[str, list[float]]] = {}
    for batch in dm.val_dataloader():
        out = teacher.net(batch["frame"], batch["tokens"])
        on_target = attention_on_target(out.p, out.grid, batch["target_mask"])
        retrieved = word_retrieval(out.word_logits, batch["bow"]).float()
        for k in range(len(on_target)):
            acc = sums.setdefault(OBJECT_CLASSES[int(batch["object"][k])], {"attention_on_target": [], "word_retrieval": []})
            if not on_target[k].isnan():
                acc["attention_on_target"].append(float(on_target[k]))
            acc["word_retrieval"].append(float(retrieved[k]))
    return {obj: {k: float(np.mean(v)) if v else float("nan") for k, v in acc.items()} for obj, acc in sorted(sums.items())}


def main(argv: list[str] | None = None) -> None:
    import argparse
    import json

    parser = argparse.ArgumentParser(description="A teacher's attention on target and word retrieval per object.")
    parser.add_argument("teacher_ckpt")
    parser.add_argument("data", help="an episode dataset, e.g. data/push_cpu (its validation split is used)")
    args = parser.parse_args(argv)
    result = per_object(args.teacher_ckpt, args.data)
    for obj, m in result.items():
        print(f"{obj:10s} attention on target {m['attention_on_target']:.3f}   word retrieval {m['word_retrieval']:.3f}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
