"""The teacher's masks for every episode of a dataset, computed once and reused.

``DATASET/masks/<key>/episode_xxx.npy`` holds uint8 [T, H, W] (mask * 255) for
one episode; ``<key>`` hashes the teacher checkpoint's bytes and the mask
settings, so a retrained teacher or other mask options get a new folder and
never read stale masks. Each file is written atomically and ``complete.json``
last, so a killed build resumes where it stopped.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tfa_lightning.core.commands import Command
from tfa_lightning.core.files import digest, json_bytes, save_npy_atomic, write_json_atomic
from tfa_lightning.data.episode import read_episode, read_png
from tfa_lightning.data.manifest import read_manifest
from tfa_lightning.lit.teacher import LitTeacher, load_teacher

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
    manifest = read_manifest(root)
    names = sorted(manifest["split"]["train"] + manifest["split"]["val"])
    teacher = load_teacher(teacher_ckpt, map_location=device)
    teacher.mask_options = {**teacher.mask_options, **(mask or {})}
    out = root / "masks" / masks_key(teacher_ckpt, teacher.mask_options)
    if _complete(out, names):
        return out
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        target = out / f"{name}.npy"
        if target.is_file():  # written atomically: present means whole
            continue
        episode = read_episode(root / name, images=False)
        size = tuple(episode.meta["image_size"])
        frames = np.stack([read_png(root / name / "frames" / f"{t:06d}.png", "frames", size)
                           for t in range(episode.length)])
        save_npy_atomic(target, frame_masks(teacher, frames, episode.command, batch_size, device))
    write_json_atomic(out / COMPLETE, {"teacher_ckpt": str(teacher_ckpt), "mask": teacher.mask_options,
                                       "episodes": names})
    return out
