"""The "disappearing gorilla" (the paper's Fig. 5): input frames, x' and m' over time.

With the generator reconnected at test time, x' (the full-frame reconstruction)
and m' (the masked one) show what the primary latent z holds: for a TFA policy
the hands and the gorilla of a visual disturbance vanish from both while the
target object stays. :func:`image_rows` draws any such rows of images (the
training callback's x, x', m, m' grid uses it too).

Beside each figure: :func:`reproduced_share`, the share of the disturbance's pixels (segmentation
label 255) that x' reproduces; :func:`closed_loop_reconstruction`, the validation windows' reconstruction
figures (m' placement, x' PSNR) on the policy's own frames; and the rows in an ``.npz``, so that
``python -m tfa_lightning.report.gorilla EVAL_TFA EVAL_WO_TFA`` puts two methods' figures side by
side (the first disturbed episode of each) with their shares.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

from tfa_lightning.core.figures import save_figure
from tfa_lightning.core.files import atomic_path
from tfa_lightning.core.images import uint8_to_unit
from tfa_lightning.models.reconstruction_metrics import reconstruction_metrics

DISTURBANCE_LABEL = 255  # segmentation label of disturbance bodies (hands, gorilla)
REPRODUCED_TOLERANCE = 32  # a pixel of x' "shows" x there when their mean channel difference is this or less (of 255)


def reproduced_share(frames: np.ndarray, segs: np.ndarray, x_prime: np.ndarray,
                     tolerance: int = REPRODUCED_TOLERANCE) -> dict[str, float | int]:
    """How much of the disturbance x' rebuilds: of the pixels labelled 255 in ``segs`` [T, H, W] over an
    episode, the share where x' [T, H, W, 3] (uint8) is within ``tolerance`` of the frame x; beside it
    the same share over every other pixel of those frames (how faithful x' is elsewhere). A policy whose
    z ignores the hand or the gorilla rebuilds little of it while it still rebuilds the rest."""
    diff = np.abs(frames.astype(np.int16) - x_prime.astype(np.int16)).mean(-1) <= tolerance
    in_view = (segs == DISTURBANCE_LABEL).reshape(len(segs), -1).any(1)
    ghost = segs[in_view] == DISTURBANCE_LABEL
    shown = diff[in_view]
    n = int(ghost.sum())
    return {"disturbance": float(shown[ghost].mean()) if n else float("nan"),
            "elsewhere": float(shown[~ghost].mean()) if n else float("nan"),
            "disturbance_pixels": n, "frames_in_view": int(in_view.sum())}


def closed_loop_reconstruction(frames: np.ndarray, masked: np.ndarray | None, x_prime: np.ndarray,
                               m_prime: np.ndarray | None) -> dict[str, float | int]:
    """What ``models.reconstruction_metrics`` says on validation windows of demonstrations, on one closed-loop
    episode instead (uint8 [T, H, W, 3] each: the frames x, the teacher's masked frames m, G's x' and m'):
    the median distance in px between the target's centroid in m' and in m beside a fixed spot's, and x'
    PSNR beside the mean frame's (x' alone without m or m'). Demonstration frames are not the policy's own
    (issue 13: m' placed the target there, 2.3 px, and not in the gorilla episode)."""
    unit = [None if a is None else uint8_to_unit(torch.from_numpy(np.ascontiguousarray(a)))
            for a in (frames, x_prime, masked, m_prime)]
    out = {k: float(v) for k, v in reconstruction_metrics(*unit).items()}
    return {**out, "frames": len(frames)}


def closed_loop_summary(shown: Sequence, masked: Mapping[int, np.ndarray]) -> dict:
    """For episodes kept with x', m' (``rollout.runner.EpisodeResult``) and their teacher's masked frames by
    seed: :func:`closed_loop_reconstruction` over the frames of every kept episode together (``all_frames``:
    as on validation windows, the fixed spot and the mean frame are those of frames from many scenes; within
    one episode they would know the scene), and of each episode alone."""
    def joined(i: int) -> np.ndarray | None:
        parts = [r.reconstructions[i] for r in shown]
        return None if any(a is None for a in parts) else np.concatenate(parts)

    frames = np.concatenate([r.frames for r in shown])
    return {"all_frames": closed_loop_reconstruction(frames, np.concatenate([masked[r.seed] for r in shown]),
                                                     joined(0), joined(1)),
            "episodes": [{"seed": r.seed, "command": r.command, "disturbed": bool(r.disturbances),
                          **closed_loop_reconstruction(r.frames, masked[r.seed], *r.reconstructions)} for r in shown]}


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


def gorilla_figure(result, path: str | Path, n_columns: int = 8, masked: np.ndarray | None = None) -> Path:
    """Fig. 5 for one episode kept with frames and reconstructions (a ``rollout.runner.EpisodeResult`` of
    ``evaluate(keep_reconstructions=...)``: ``frames``, ``segs``, ``reconstructions``, ``disturbances``);
    ``masked``: the teacher's masked frames m of the episode (uint8 [T, H, W, 3]), the row m' is compared with."""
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
    share = reproduced_share(result.frames, result.segs, x_prime) if result.segs is not None else None
    rows = {"x": result.frames[steps], "x'": x_prime[steps]}
    if masked is not None:
        rows["m"] = masked[steps]
    if m_prime is not None:
        rows["m'"] = m_prime[steps]
    placed = closed_loop_reconstruction(result.frames, masked, x_prime, m_prime) \
        if masked is not None and m_prime is not None else None  # a policy without the masked branch: none
    title = f"{result.command} (seed {result.seed}; disturbance: {kinds}; red = in view)"
    if share is not None and share["disturbance_pixels"]:
        title += f"\nx' rebuilds {share['disturbance']:.0%} of the disturbance's pixels, {share['elsewhere']:.0%} elsewhere"
    if placed is not None:
        title += (f"\nm' {placed['m_centroid_px']:.1f} px from m's target (this episode's own mean spot: "
                  f"{placed['m_centroid_px_mean']:.1f})")
    path = Path(path)
    with atomic_path(path.with_suffix(".npz")) as tmp:  # for the side-by-side figure of two methods
        np.savez_compressed(tmp, steps=steps, in_view=np.array(in_view), **{f"row_{k}": v for k, v in rows.items()},
                            info=np.array(json.dumps({"command": result.command, "seed": result.seed,
                                                      "kinds": kinds, "share": share, "placed": placed})))
    return image_rows(rows, path, column_titles=[f"t={t}" for t in steps], highlight=in_view, title=title)


def _first_figure(folder: Path) -> Path:
    """The gorilla figure data of an eval.py output folder: the disturbed protocol's, lowest seed first."""
    found = sorted(folder.glob("gorilla_*.npz"), key=lambda p: (p.stem.split("_")[1] == "benign", p.stem))
    if not found:
        raise FileNotFoundError(f"{folder} holds no gorilla_*.npz: pass the out= folder of python eval.py ckpt=... "
                                "disturbance=visual with a policy that has a generator (n_videos >= 1)")
    return found[0]


def side_by_side(folders: Sequence[str | Path], path: str | Path) -> dict[str, dict]:
    """One figure of the rows of each folder's first disturbed episode (method names from results.json)
    and the shares of the disturbance each x' rebuilds; returns {method: info}."""
    rows: dict[str, np.ndarray] = {}
    infos: dict[str, dict] = {}
    titles, highlight = None, None
    folders = list(map(Path, folders))
    figures = [_first_figure(f) for f in folders]  # a folder without one fails here, by name
    methods = [json.loads((f / "results.json").read_text())["meta"].get("method") or f.name for f in folders]
    for folder, method, figure in zip(folders, methods, figures):
        data = np.load(figure, allow_pickle=False)
        info = json.loads(str(data["info"]))
        if methods.count(method) > 1:  # two runs of one method (e.g. two TFA variants): told apart by folder
            method = f"{method} ({folder.name})"
        infos[method] = info
        titles = titles or [f"t={t}" for t in data["steps"]]
        highlight = highlight if highlight is not None else [bool(v) for v in data["in_view"]]
        for key in (k for k in data.files if k.startswith("row_")):
            rows[f"{method}: {key[4:]}"] = data[key]
    image_rows(rows, path, column_titles=titles, highlight=highlight,
               title="\n".join(f"{m}: x' rebuilds {i['share']['disturbance']:.0%} of the disturbance "
                               f"(seed {i['seed']}, {i['kinds']})" for m, i in infos.items()
                               if i["share"] and i["share"]["disturbance_pixels"]))
    return infos


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="The disappearing gorilla of two or more eval.py runs side by side.")
    parser.add_argument("folders", nargs="+", help="eval.py out= folders (disturbance=visual)")
    parser.add_argument("--out", default="gorilla_side_by_side.png")
    args = parser.parse_args(argv)
    infos = side_by_side(args.folders, args.out)
    for method, info in infos.items():
        s = info["share"] or {}
        print(f"{method:14s} {info['command']} seed {info['seed']} ({info['kinds']}): x' rebuilds "
              f"{s.get('disturbance', float('nan')):.1%} of {s.get('disturbance_pixels', 0)} disturbance pixels "
              f"in {s.get('frames_in_view', 0)} frames, {s.get('elsewhere', float('nan')):.1%} of the others"
              + (f"; m' {info['placed']['m_centroid_px']:.1f} px from m's target" if info.get("placed") else ""))
    print(args.out)
    print(json.dumps(infos))


if __name__ == "__main__":
    main()
