"""The teacher's attention per command, from a checkpoint and a dataset's validation frames:
``python -m tfa_lightning.report.attention CKPT DATA`` (the metrics: ``models.attention_metrics``).
Issue 10's figures: on target, on a same-colour look-alike, on the teacher's regions (p) and on the
mask the policy sees; the minimum over commands beside the mean. ``--curves RUN/csv/metrics.csv...``
prints what teacher runs logged epoch by epoch (the ablation tables of docs/results/)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from tfa_lightning.core.commands import COMMANDS, CONTENT_INDEX, WORD_INDEX, parse_command, words
from tfa_lightning.core.images import unit_to_uint8
from tfa_lightning.lit.datamodule import EpisodeDataModule
from tfa_lightning.lit.teacher import load_teacher
from tfa_lightning.models.attention_metrics import attention_on_target, mask_share, word_retrieval
from tfa_lightning.report.gorilla import image_rows

METRICS = ("attention_on_target", "attention_on_lookalike", "mask_on_target", "mask_on_lookalike", "word_retrieval")


@torch.no_grad()
def per_command(teacher_ckpt: str | Path, root: str | Path, subsample: int = 3) -> dict[str, dict[str, float]]:
    """A teacher on the validation frames of ``root``, per command: the share of attention (p, on the
    teacher's regions) and of the mask the policy sees (m = x * mask: resized to the frame and
    smoothed, ``models.mask.teacher_mask``) on the target and on the objects of the target's colour,
    and word retrieval; ``frames`` counted, ``lookalike_frames`` those with a look-alike in view."""
    teacher = load_teacher(teacher_ckpt)
    dm = EpisodeDataModule(root, mode="frames", batch_size=64, subsample=subsample)
    dm.setup()
    sums: dict[str, dict[str, list[float]]] = {}
    for batch in dm.val_dataloader():
        out = teacher.net(batch["frame"], batch["tokens"])
        mask = teacher.mask(batch["frame"], batch["tokens"], out)
        target, lookalike = batch["target_mask"].float(), batch["lookalike_mask"].float()
        values = {"attention_on_target": attention_on_target(out.p, out.grid, batch["target_mask"]),
                  "attention_on_lookalike": attention_on_target(out.p, out.grid, batch["lookalike_mask"]),
                  "mask_on_target": mask_share(mask, target), "mask_on_lookalike": mask_share(mask, lookalike),
                  "word_retrieval": word_retrieval(out.word_logits, batch["bow"], CONTENT_INDEX).float()}
        for k in range(len(batch["frame"])):
            acc = sums.setdefault(COMMANDS[int(batch["command"][k])].name, {m: [] for m in METRICS})
            for m, v in values.items():
                if not v[k].isnan():
                    acc[m].append(float(v[k]))
    return {name: {**{m: float(np.mean(v)) if v else float("nan") for m, v in acc.items()},
                   "frames": len(acc["word_retrieval"]), "lookalike_frames": len(acc["attention_on_lookalike"])}
            for name, acc in sorted(sums.items())}


def markdown(result: dict[str, dict[str, float]]) -> str:
    """The per-command table, then the minimum and the mean over commands (each command weighs the same)."""
    heads = ["p on target", "p on look-alike", "mask on target", "mask on look-alike", "word retrieval"]
    lines = ["| command | " + " | ".join(heads) + " | frames (with a look-alike) |", "|---|" + "---|" * (len(heads) + 1)]
    for name, r in result.items():
        lines.append(f"| {name} | " + " | ".join(f"{r[m]:.3f}" for m in METRICS)
                     + f" | {r['frames']} ({r['lookalike_frames']}) |")
    for label, fn in (("**min**", np.nanmin), ("**mean**", np.nanmean)):
        lines.append(f"| {label} | " + " | ".join(f"{fn([r[m] for r in result.values()]):.3f}" for m in METRICS) + " | |")
    return "\n".join(lines) + "\n"


def _heat(values: torch.Tensor, grid: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """A map over the regions [B, k] as grey uint8 images [B, H, W, 3], each scaled to its own maximum."""
    v = values.view(-1, 1, *grid)
    v = v / v.flatten(1).amax(1).clamp_min(1e-8)[:, None, None, None]
    v = torch.nn.functional.interpolate(v, size=size, mode="nearest")[:, 0]
    return (v * 255).round().to(torch.uint8)[..., None].expand(-1, -1, -1, 3).numpy()


@torch.no_grad()
def probe_figure(teacher_ckpt: str | Path, root: str | Path, command: str, path: str | Path, n: int = 6,
                 maps: tuple[str, ...] = ()) -> Path:
    """Where a teacher looks for one command (``push_white_plate``): rows of validation frames, the
    attention p, the region detector's map of each word of ``maps`` (default: the command's colour and
    object words; teachers trained with ``mil_weight``) and the target's pixels, one column per episode."""
    teacher = load_teacher(teacher_ckpt)
    wanted = parse_command(command)
    maps = maps or tuple(words(wanted.colour) + words(wanted.object))
    dm = EpisodeDataModule(root, mode="frames", batch_size=64, subsample=3)
    dm.setup()
    frames, tokens, targets, seen = [], [], [], set()
    for batch in dm.val_dataloader():
        for i in (batch["command"] == COMMANDS.index(wanted)).nonzero().flatten().tolist():
            if len(frames) < n and int(batch["episode"][i]) not in seen:
                seen.add(int(batch["episode"][i]))
                frames.append(batch["frame"][i]), tokens.append(batch["tokens"][i]), targets.append(batch["target_mask"][i])
    if not frames:
        raise ValueError(f"{root}: its validation split holds no episode of {command!r}")
    frame, token = torch.stack(frames), torch.stack(tokens)
    size = tuple(frame.shape[-2:])
    phi, grid = teacher.net.backbone(frame)
    out = teacher.net.attend(phi, grid, token)
    rows = {"x": unit_to_uint8(frame), "p": _heat(out.p, grid, size)}
    if teacher.net.detector is not None:
        r = torch.sigmoid(teacher.net.detector(phi))
        rows.update({f"detector: {w}": _heat(r[..., WORD_INDEX[w]], grid, size) for w in maps})
    rows["target"] = (torch.stack(targets).to(torch.uint8) * 255)[..., None].expand(-1, -1, -1, 3).numpy()
    return image_rows(rows, path, title=f"{wanted.sentence}: where the teacher looks (each map scaled to its maximum)")


def ablation_markdown(results: dict[str, dict[str, dict[str, float]]]) -> str:
    """One row per teacher (an ablation): p on target per command, its minimum and mean, the mean
    p on a look-alike, the mask on target's minimum, and word retrieval's mean."""
    commands = sorted({c for r in results.values() for c in r})
    bare = [c.removeprefix("push_").removeprefix("pick_") for c in commands]
    heads = [b if bare.count(b) == 1 else c for b, c in zip(bare, commands)]  # task=all: pick_red_bowl, push_red_bowl
    lines = ["| teacher | " + " | ".join(heads) + " | **min** | mean | p on look-alike | mask on target, min "
             "| word retrieval |", "|---|" + "---|" * (len(heads) + 5)]
    for name, r in results.items():
        on = [r.get(c, {}).get("attention_on_target", float("nan")) for c in commands]
        look = np.nanmean([v["attention_on_lookalike"] for v in r.values()])
        mask = np.nanmin([v["mask_on_target"] for v in r.values()])
        words = np.nanmean([v["word_retrieval"] for v in r.values()])
        lines.append(f"| {name} | " + " | ".join(f"{v:.3f}" for v in on)
                     + f" | **{np.nanmin(on):.3f}** | {np.nanmean(on):.3f} | {look:.3f} | {mask:.3f} | {words:.3f} |")
    return "\n".join(lines) + "\n"


def logged_epochs(metrics_csv: str | Path) -> list[dict]:
    """The validation rows a teacher run logged (``outputs/RUN/csv/metrics.csv``, Lightning's CSV logger):
    per epoch, p on each command's target and the run's minimum, mean, look-alike share and word retrieval
    (None where that run did not log it)."""
    import csv

    path = Path(metrics_csv)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file; give a teacher run's csv/metrics.csv")
    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("val/attention_on_target")]
    if not rows:
        raise ValueError(f"{path} has no validation rows with val/attention_on_target: is it a teacher run's "
                         "csv/metrics.csv, and did the run finish an epoch?")
    head = "val/attention_on_target/"

    def value(r, key):
        return float(r[key]) if r.get(key) else None

    return [{"epoch": int(r["epoch"]), "steps": int(r["step"]) + 1,
             "per_command": {k[len(head):]: float(v) for k, v in r.items() if k.startswith(head) and v},
             **{name: value(r, f"val/{key}") for name, key in (("min", "attention_on_target_min"),
                                                               ("mean", "attention_on_target"),
                                                               ("lookalike", "attention_on_lookalike"),
                                                               ("word_retrieval", "word_retrieval"))}}
            for r in rows]


def epochs_markdown(runs: dict[str, str | Path], last: bool = False) -> str:
    """One row per validation epoch of each teacher run (``last``: its final epoch only), from the runs'
    metrics.csv: p on each command's target (the commands any run logged), the minimum over commands, the
    mean, the look-alike share and word retrieval; "-" where a run did not log a value."""
    epochs = {label: logged_epochs(path) for label, path in runs.items()}
    commands = sorted({c for rows in epochs.values() for r in rows for c in r["per_command"]})
    heads = [c.replace("_", " ") for c in commands]
    lines = ["| run | epoch | steps | " + " | ".join(heads) + " | **min** | mean | look-alike | word retrieval |",
             "|---|---|---|" + "---|" * (len(heads) + 4)]

    def f(v):
        return "-" if v is None else f"{v:.3f}"

    for label, rows in epochs.items():
        for r in rows[-1:] if last else rows:
            lines.append(f"| {label} | {r['epoch']} | {r['steps']} | "
                         + " | ".join(f(r["per_command"].get(c)) for c in commands)
                         + f" | **{f(r['min'])}** | {f(r['mean'])} | {f(r['lookalike'])} | {f(r['word_retrieval'])} |")
    return "\n".join(lines) + "\n"


def _run_name(path: str | Path) -> str:
    """A row's default name: the run folder of RUN/csv/metrics.csv or RUN/checkpoints/teacher.ckpt, else the
    file's own stem (logs copied into docs/results/ side by side keep apart)."""
    p = Path(path).resolve()
    return p.parent.parent.name if p.name in ("metrics.csv", "teacher.ckpt") else p.stem


def main(argv: list[str] | None = None) -> None:
    import argparse
    import json

    parser = argparse.ArgumentParser(description="A teacher's attention and mask on the target and on same-colour "
                                                 "look-alikes, and its word retrieval, per command; with several "
                                                 "teachers, one row each (an ablation table).")
    parser.add_argument("paths", nargs="+", metavar="CKPT... DATA",
                        help="teacher checkpoint(s), then an episode dataset, e.g. data/push_cpu (its validation split)")
    parser.add_argument("--names", nargs="*", help="row names for several teachers (default: their run folders)")
    parser.add_argument("--subsample", type=int, default=3, help="every n-th validation frame (default 3)")
    parser.add_argument("--probe", metavar="COMMAND", help="also draw where the (first) teacher looks for this command "
                                                          "(e.g. push_white_plate): frames, p, detector maps, target")
    parser.add_argument("--out", default="teacher_probe.png", help="the --probe figure (PNG)")
    parser.add_argument("--curves", action="store_true", help="the paths are teacher runs' csv/metrics.csv files: "
                                                              "print what they logged, one row per epoch")
    parser.add_argument("--last", action="store_true", help="with --curves: each run's last epoch only")
    args = parser.parse_args(argv)
    if args.curves:
        names = args.names or [_run_name(p) for p in args.paths]
        if len(names) != len(args.paths):
            parser.error(f"--names gives {len(names)} names for {len(args.paths)} metrics files")
        print(epochs_markdown(dict(zip(names, args.paths)), last=args.last), end="")
        return
    if len(args.paths) < 2:
        parser.error("give at least one teacher checkpoint and then the dataset")
    *ckpts, data = args.paths
    if args.probe:
        print(f"probe: {probe_figure(ckpts[0], data, args.probe, args.out)}")
    if len(ckpts) == 1 and not args.names:
        result = per_command(ckpts[0], data, args.subsample)
        print(markdown(result), end="")
        print(json.dumps(result))
        return
    names = args.names or [_run_name(c) for c in ckpts]
    if len(names) != len(ckpts):
        parser.error(f"--names gives {len(names)} names for {len(ckpts)} teachers")
    results = {n: per_command(c, data, args.subsample) for n, c in zip(names, ckpts)}
    print(ablation_markdown(results), end="")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
