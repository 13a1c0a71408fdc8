"""The teacher's attention per target object, from a checkpoint and a dataset's validation frames:
``python -m tfa_lightning.report.attention CKPT DATA`` (the metrics: ``models.attention_metrics``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from tfa_lightning.core.commands import CONTENT_INDEX, OBJECT_CLASSES
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher
from tfa_lightning.models.attention_metrics import attention_on_target, word_retrieval


@torch.no_grad()
def per_object(teacher_ckpt: str | Path, root: str | Path, subsample: int = 3) -> dict[str, dict[str, float]]:
    """Attention on target and word retrieval of a teacher on the validation frames of ``root``, per target object."""
    teacher = load_teacher(teacher_ckpt)
    dm = EpisodeDataModule(root, mode="frames", batch_size=64, subsample=subsample)
    dm.setup()
    sums: dict[str, dict[str, list[float]]] = {}
    for batch in dm.val_dataloader():
        out = teacher.net(batch["frame"], batch["tokens"])
        on_target = attention_on_target(out.p, out.grid, batch["target_mask"])
        retrieved = word_retrieval(out.word_logits, batch["bow"], CONTENT_INDEX).float()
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
