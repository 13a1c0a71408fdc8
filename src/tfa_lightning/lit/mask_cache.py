"""The teacher's masks for every episode of a dataset, computed once and reused.

``DATASET/masks/<key>/episode_xxx.npy`` holds uint8 [T, H, W] (mask * 255) for
one episode; ``<key>`` hashes the teacher checkpoint's bytes and the mask
settings, so a retrained teacher or other mask options get a new folder and
never read stale masks. Each file is written atomically and ``complete.json``
last, so a killed build resumes where it stopped.

``DATASET/masks/oracle-<key>/`` (``model.teacher.oracle``, beyond the paper, a diagnostic): the target's
pixels from the recorded segmentation, smoothed like the teacher's Gaussian mask. It is what a teacher whose
attention were all on the named object would give, so a policy trained on it says how far the teacher's
errors hold a policy back. It reads labels the method never has: it is not the paper's method, it is a ceiling.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tfa_lightning.core.commands import Command
from tfa_lightning.core.files import digest, json_bytes, save_npy_atomic, write_json_atomic
from tfa_lightning.data.episode import SEG_TARGET, Episode, read_episode, read_png
from tfa_lightning.data.manifest import read_manifest
from tfa_lightning.lit.teacher import LitTeacher, load_teacher
from tfa_lightning.models.mask import gaussian_blur, unit_max

COMPLETE = "complete.json"


def masks_key(teacher_ckpt: str | Path, mask: dict[str, Any]) -> str:
    """The cache key: a hash of the checkpoint file's contents and the mask settings."""
    return digest(Path(teacher_ckpt), json_bytes(mask))


def _complete(out: Path, names: list[str]) -> bool:
    try:
        done = json.loads((out / COMPLETE).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return False
    return done.get("episodes") == names and all((out / f"{n}.npy").is_file() for n in names)


@torch.no_grad()
def frame_masks(teacher: LitTeacher, frames: np.ndarray, command: Command, batch_size: int = 64,
                device: str = "cpu") -> np.ndarray:
    """The teacher's masks uint8 [T, H, W] (mask * 255) of frames uint8 [T, H, W, 3] for ``command``."""
    tokens = torch.from_numpy(command.tokens()).to(device)
    masks = []
    for i in range(0, len(frames), batch_size):
        x = torch.from_numpy(np.ascontiguousarray(frames[i:i + batch_size])).to(device).permute(0, 3, 1, 2).float()
        masks.append(teacher.mask(x / 127.5 - 1, tokens.expand(len(x), -1)))
    return (torch.cat(masks) * 255).round().to(torch.uint8).cpu().numpy()


def masked_frames(frames: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """m = x * mask as uint8 images (the policy's masked frames, as it sees them: mid-grey where masked out)."""
    unit = frames.astype(np.float32) / 127.5 - 1
    return ((unit * (masks[..., None] / 255.0) + 1) * 127.5).round().clip(0, 255).astype(np.uint8)


@torch.no_grad()
def build_mask_cache(teacher_ckpt: str | Path, dataset_root: str | Path, batch_size: int = 64,
                     device: str = "cpu", mask: dict[str, Any] | None = None) -> Path:
    """The folder of the teacher's masks for every episode of ``dataset_root`` (built when missing).

    ``mask`` overrides the checkpoint's mask settings (model.mask) for this cache.
    """
    root = Path(dataset_root)
    names = _episode_names(root)
    teacher = load_teacher(teacher_ckpt, map_location=device)
    teacher.mask_options = {**teacher.mask_options, **(mask or {})}
    out = root / "masks" / masks_key(teacher_ckpt, teacher.mask_options)
    if _complete(out, names):
        return out
    return _fill(root, out, names, "frames",
                 lambda episode, frames: frame_masks(teacher, frames, episode.command, batch_size, device),
                 {"teacher_ckpt": str(teacher_ckpt), "mask": teacher.mask_options})


def _episode_names(root: Path) -> list[str]:
    """The episodes a policy trains and validates on: every mask cache covers these."""
    manifest = read_manifest(root)
    return sorted(manifest["split"]["train"] + manifest["split"]["val"])


def _fill(root: Path, out: Path, names: list[str], kind: str, masks_of: Callable[[Episode, np.ndarray], np.ndarray],
          info: dict[str, Any]) -> Path:
    """``out/<name>.npy`` = ``masks_of(episode, its images of kind)`` ("frames" or "seg") for each episode not yet
    there, then ``complete.json`` (``info`` and the episodes) last."""
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        target = out / f"{name}.npy"
        if target.is_file():  # written atomically: present means whole
            continue
        episode = read_episode(root / name, images=False)
        size = tuple(episode.meta["image_size"])
        images = np.stack([read_png(root / name / kind / f"{t:06d}.png", kind, size) for t in range(episode.length)])
        try:
            save_npy_atomic(target, masks_of(episode, images))
        except ValueError as e:
            raise ValueError(f"{root / name}: {e}") from None
    write_json_atomic(out / COMPLETE, {**info, "episodes": names})
    return out


ORACLE_VERSION = 1  # in the oracle cache's key: a change to how its masks are made gets a new folder


def oracle_masks(segs: np.ndarray, sigma_px: float) -> np.ndarray:
    """uint8 [T, H, W] (mask * 255): the target's pixels of ``segs`` [T, H, W] smoothed by ``sigma_px``, max 255
    in each frame. A frame where the target is hidden (under the hand at the grasp) keeps the mask of the last
    frame that showed it (the first that showed it, before), as a teacher that tracks the object would."""
    seen = segs == SEG_TARGET
    visible = seen.reshape(len(seen), -1).any(1)
    if not visible.any():
        raise ValueError("the target is in no frame of this episode's seg/: no oracle mask can be made")
    last = np.maximum.accumulate(np.where(visible, np.arange(len(seen)), -1))
    held = seen[np.where(last < 0, np.argmax(visible), last)].astype(np.float32)
    m = unit_max(gaussian_blur(torch.from_numpy(held)[:, None], float(sigma_px)))[:, 0]
    return (m * 255).round().to(torch.uint8).numpy()


def build_oracle_mask_cache(dataset_root: str | Path, sigma_px: float) -> Path:
    """The folder of oracle masks (``oracle_masks``) for every episode of ``dataset_root`` (built when missing)."""
    root = Path(dataset_root)
    names = _episode_names(root)
    settings = {"oracle": ORACLE_VERSION, "sigma_px": float(sigma_px)}
    out = root / "masks" / f"oracle-{digest(json_bytes(settings), length=10)}"
    if _complete(out, names):
        return out
    return _fill(root, out, names, "seg", lambda _, segs: oracle_masks(segs, sigma_px), settings)
