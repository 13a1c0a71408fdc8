"""Episode folders: write (atomically), read and validate one demonstration.

Layout (docs/ARCHITECTURE.md, "Episode folders")::

    episode_000123/meta.json           format_version, command, task, object, colour, seed, length, ...
    episode_000123/frames/000000.png   RGB, lossless
    episode_000123/seg/000000.png      uint8 segmentation labels
    episode_000123/states.npy          float32 [T, 8]
    episode_000123/actions.npy         float32 [T, 8]

A folder is written under a hidden temporary name beside its final one and
renamed only when every file is on disk, so a reader (or a resumed
collection) never sees half an episode. Every problem a reader finds raises
an :class:`EpisodeError` naming the path and what is wrong.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tfa_lightning.core.commands import Command, parse_command

FORMAT_VERSION = 2  # 2: issue 9 scenes (rivals in the push strip, look-alikes) and seed ranges
STATE_DIM = 8
TMP_PREFIX = ".tmp-"  # leftovers of killed writers; collect removes them
META_KEYS = ("format_version", "command", "task", "object", "colour", "seed", "length",
             "renderer", "image_size", "distractors", "success")


class EpisodeError(ValueError):
    """An episode folder that cannot be used; the message names the path and the problem."""

    def __init__(self, path: Path | str, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


def episode_name(index: int) -> str:
    """Folder name of episode ``index`` (collect derives it from the command and attempt)."""
    return f"episode_{index:06d}"


def episode_index(name: str) -> int:
    """Inverse of :func:`episode_name`."""
    return int(name.rsplit("_", 1)[1])


@dataclass
class Episode:
    """One demonstration as arrays (frames/segs are None when read without images)."""

    path: Path
    meta: dict[str, Any]
    states: np.ndarray  # float32 [T, 8]
    actions: np.ndarray  # float32 [T, 8]
    frames: np.ndarray | None = None  # uint8 [T, H, W, 3]
    segs: np.ndarray | None = None  # uint8 [T, H, W]

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def index(self) -> int:
        return episode_index(self.path.name)

    @property
    def length(self) -> int:
        return int(self.meta["length"])

    @property
    def command(self) -> Command:
        return parse_command(self.meta["command"])


# ---------------------------------------------------------------- writing


def _write_bytes(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - cv2 fails only on invalid arrays, checked before
        raise RuntimeError("cv2 could not encode a PNG")
    return buf.tobytes()


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return buf.getvalue()


def _check_arrays(where: Path | str, frames: np.ndarray, segs: np.ndarray, states: np.ndarray,
                  actions: np.ndarray) -> int:
    """Length T of consistent episode arrays; EpisodeError otherwise."""
    T = len(states)
    checks = (
        ("frames", frames, np.uint8, 4),
        ("seg", segs, np.uint8, 3),
        ("states", states, np.float32, 2),
        ("actions", actions, np.float32, 2),
    )
    for key, arr, dtype, ndim in checks:
        if arr.dtype != dtype or arr.ndim != ndim:
            raise EpisodeError(where, f"{key} must be {np.dtype(dtype).name} with {ndim} dims, "
                                      f"got {arr.dtype} {arr.shape}")
        if len(arr) != T:
            raise EpisodeError(where, f"length mismatch: {key} has {len(arr)} steps, states {T}")
    if T == 0:
        raise EpisodeError(where, "episode has no steps")
    if frames.shape[3] != 3 or segs.shape[1:] != frames.shape[1:3]:
        raise EpisodeError(where, f"frames {frames.shape} must be [T,H,W,3] and seg {segs.shape} [T,H,W]")
    for key, arr in (("states", states), ("actions", actions)):
        if arr.shape[1] != STATE_DIM:
            raise EpisodeError(where, f"{key} must be [T, {STATE_DIM}], got {arr.shape}")
    return T


def write_episode(root: Path | str, name: str, frames: np.ndarray, segs: np.ndarray,
                  states: np.ndarray, actions: np.ndarray, meta: dict[str, Any]) -> Path:
    """Write ``root/name`` atomically and return its path.

    Everything goes to a hidden temporary folder beside the final one (same file
    system, so the rename is atomic), each file is fsynced, then the folder is
    renamed. If ``root/name`` already exists (e.g. a concurrent writer of the same
    deterministic episode won the race) the new copy is discarded.
    """
    root = Path(root)
    final = root / name
    T = _check_arrays(final, frames, segs, states, actions)
    tmp = root / f"{TMP_PREFIX}{name}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    (tmp / "frames").mkdir(parents=True)
    (tmp / "seg").mkdir()
    try:
        for t in range(T):
            _write_bytes(tmp / "frames" / f"{t:06d}.png", _png(cv2.cvtColor(frames[t], cv2.COLOR_RGB2BGR)))
            _write_bytes(tmp / "seg" / f"{t:06d}.png", _png(segs[t]))
        _write_bytes(tmp / "states.npy", _npy(states))
        _write_bytes(tmp / "actions.npy", _npy(actions))
        full_meta = {**meta, "format_version": FORMAT_VERSION, "length": T,
                     "image_size": [int(frames.shape[1]), int(frames.shape[2])]}
        _write_bytes(tmp / "meta.json", json.dumps(full_meta, indent=1, sort_keys=True).encode())
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / "meta.json").exists():
                raise
            shutil.rmtree(tmp, ignore_errors=True)
        dir_fd = os.open(root, os.O_RDONLY)  # make the rename itself durable
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


# ---------------------------------------------------------------- reading and validation


def read_meta(path: Path | str) -> dict[str, Any]:
    """meta.json of an episode folder, checked for format version and keys."""
    path = Path(path)
    if not path.is_dir():
        raise EpisodeError(path, "episode folder does not exist")
    meta_path = path / "meta.json"
    try:
        meta = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise EpisodeError(meta_path, "missing file meta.json") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise EpisodeError(meta_path, f"unreadable JSON ({e})") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise EpisodeError(meta_path, f"format_version {meta.get('format_version')!r}, this code reads "
                                      f"{FORMAT_VERSION}: recollect the dataset with collect.py")
    missing = [k for k in META_KEYS if k not in meta]
    if missing:
        raise EpisodeError(meta_path, f"missing keys {missing}")
    if not isinstance(meta["length"], int) or meta["length"] <= 0:
        raise EpisodeError(meta_path, f"length must be a positive int, got {meta['length']!r}")
    return meta


def _read_npy(path: Path, T: int) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise EpisodeError(path, f"missing file {path.name}") from None
    except (ValueError, OSError, EOFError) as e:
        raise EpisodeError(path, f"unreadable .npy ({e})") from None
    if arr.dtype != np.float32 or arr.shape != (T, STATE_DIM):
        raise EpisodeError(path, f"wrong shape/dtype: expected float32 ({T}, {STATE_DIM}), "
                                 f"got {arr.dtype} {arr.shape}")
    return arr


def _check_png_files(path: Path, T: int) -> None:
    for sub in ("frames", "seg"):
        folder = path / sub
        if not folder.is_dir():
            raise EpisodeError(folder, f"missing folder {sub}/")
        expected = {f"{t:06d}.png" for t in range(T)}
        present = {p.name for p in folder.iterdir()}
        if present != expected:
            lost = sorted(expected - present)
            extra = sorted(present - expected)
            raise EpisodeError(folder, f"length mismatch: meta says {T} steps; "
                                       f"missing {lost[:3]}{'...' if len(lost) > 3 else ''}, "
                                       f"unexpected {extra[:3]}{'...' if len(extra) > 3 else ''}")


def read_png(path: Path | str, kind: str, image_size: tuple[int, int]) -> np.ndarray:
    """One frame (``kind="frames"``: uint8 RGB [H,W,3]) or seg (``"seg"``: uint8 [H,W])."""
    buf = np.fromfile(path, dtype=np.uint8) if os.path.exists(path) else None
    if buf is None:
        raise EpisodeError(path, "missing file")
    flag = cv2.IMREAD_COLOR if kind == "frames" else cv2.IMREAD_UNCHANGED
    image = cv2.imdecode(buf, flag) if buf.size else None
    if image is None:
        raise EpisodeError(path, "unreadable PNG (truncated or corrupt): recollect this episode")
    H, W = image_size
    expected = (H, W, 3) if kind == "frames" else (H, W)
    if image.shape != expected or image.dtype != np.uint8:
        raise EpisodeError(path, f"wrong shape/dtype: expected uint8 {expected}, got {image.dtype} {image.shape}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if kind == "frames" else image


def _open(path: Path) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    meta = read_meta(path)
    T = meta["length"]
    _check_png_files(path, T)
    return meta, _read_npy(path / "states.npy", T), _read_npy(path / "actions.npy", T)


def validate_episode(path: Path | str, decode: bool = False) -> dict[str, Any]:
    """Check an episode folder and return its meta; EpisodeError naming path and problem otherwise.

    Always checks meta, file presence and counts, and the arrays' shapes and dtypes;
    ``decode=True`` also decodes every PNG (slower; readers decode on access anyway).
    """
    return read_episode(path, images=decode).meta


def read_episode(path: Path | str, images: bool = True) -> Episode:
    """Read and validate an episode folder; ``images=False`` skips decoding frames and seg."""
    path = Path(path)
    meta, states, actions = _open(path)
    episode = Episode(path=path, meta=meta, states=states, actions=actions)
    if images:
        T, size = meta["length"], tuple(meta["image_size"])
        episode.frames = np.stack([read_png(path / "frames" / f"{t:06d}.png", "frames", size) for t in range(T)])
        episode.segs = np.stack([read_png(path / "seg" / f"{t:06d}.png", "seg", size) for t in range(T)])
    return episode
