"""Does E's z, at an episode's first frame (arm at home, before it shows the way), hold where the
named target is? And how much does the command move it?

For each policy checkpoint: mu = E(x_0, I_c) on the first frame of every episode; a ridge regression
from mu to the centroid of the teacher's mask m_0 (the target as the teacher sees it), fitted on the
train episodes, scored on the validation episodes (R^2, median error in px, against the train-mean
position). Then the same validation frames with the next push command's words: how far that moves the
ridge's prediction and mu itself (over mu's spread across scenes). A policy trained with L_where
(``model.loss_weights.where``) has its own read-out of the position: its median error on the validation and the train first frames is the last column.

    python docs/results/session9-command/probe_where.py DATASET TEACHER_CKPT POLICY_CKPT [POLICY_CKPT ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.data.episode import read_episode, read_png
from tfa_lightning.data.manifest import read_manifest
from tfa_lightning.lit.mask_cache import build_mask_cache
from tfa_lightning.lit.policy import load_policy
from tfa_lightning.models.reconstruction_metrics import weighted_centroid

PUSH = [c for c in COMMANDS if c.task == "push"]


def first_frames(root: Path, masks: Path, names: list[str]):
    frames, centroids, commands = [], [], []
    for n in names:
        episode = read_episode(root / n, images=False)
        frames.append(read_png(root / n / "frames" / "000000.png", "frames", tuple(episode.meta["image_size"])))
        centroids.append(np.load(masks / f"{n}.npy")[0].astype(np.float32))
        commands.append(episode.command)
    c = weighted_centroid(torch.from_numpy(np.stack(centroids))).numpy()
    return np.stack(frames), c, commands


def mus(policy, frames: np.ndarray, commands) -> np.ndarray:
    x = torch.from_numpy(frames).permute(0, 3, 1, 2).float() / 127.5 - 1
    bow = torch.stack([torch.from_numpy(c.bag_of_words()) for c in commands]).float()
    with torch.no_grad():
        mu, _ = policy.encoder(x, policy.command_input(bow))
    return mu.numpy()


def ridge(z: np.ndarray, y: np.ndarray, lam: float = 1.0) -> np.ndarray:
    z1 = np.c_[z, np.ones(len(z))]
    return np.linalg.solve(z1.T @ z1 + lam * np.eye(z1.shape[1]), z1.T @ y)


def predict(w: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.c_[z, np.ones(len(z))] @ w


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("teacher")
    ap.add_argument("policies", nargs="+")
    a = ap.parse_args()
    torch.set_num_threads(1)
    root = Path(a.dataset)
    masks = build_mask_cache(a.teacher, root)
    split = read_manifest(root)["split"]
    xt, yt, ct = first_frames(root, masks, split["train"])
    xv, yv, cv = first_frames(root, masks, split["val"])
    swapped = [PUSH[(PUSH.index(c) + 1) % len(PUSH)] for c in cv]
    base = np.median(np.linalg.norm(yv - yt.mean(0), axis=1))
    base_t = np.median(np.linalg.norm(yt - yt.mean(0), axis=1))
    print(f"{len(xt)} train / {len(xv)} validation first frames; mean-position baseline: median {base:.2f} px "
          f"(train: {base_t:.2f} px)\n")
    print("| policy | R^2 (val) | median error (px) | prediction moved by another command (px) "
          "| mu moved / mu's spread | L_where read-out: median error, val / train (px) |")
    print("|---|---|---|---|---|---|")
    for path in a.policies:
        policy = load_policy(path)
        zt, zv, zs = mus(policy, xt, ct), mus(policy, xv, cv), mus(policy, xv, swapped)
        w = ridge(zt, yt)
        pv, ps = predict(w, zv), predict(w, zs)
        r2 = 1 - ((pv - yv) ** 2).sum() / ((yv - yv.mean(0)) ** 2).sum()
        moved = np.linalg.norm(zs - zv, axis=1).mean() / np.linalg.norm(zv - zv.mean(0), axis=1).mean()
        head = "-"
        if policy.where is not None:  # its (row, column) in [-1, 1] -> pixels
            errors = []
            for z, y in ((zv, yv), (zt, yt)):
                with torch.no_grad():
                    rc = (policy.where(torch.from_numpy(z)).numpy() + 1) / 2 * (np.array(xv.shape[1:3]) - 1)
                errors.append(f"{np.median(np.linalg.norm(rc - y, axis=1)):.2f}")
            head = " / ".join(errors)
        print(f"| {path} | {r2:.3f} | {np.median(np.linalg.norm(pv - yv, axis=1)):.2f} "
              f"| {np.median(np.linalg.norm(ps - pv, axis=1)):.2f} | {moved:.3f} | {head} |")


if __name__ == "__main__":
    main()
