"""Episode folders: write (atomically), read and validate one demonstration.

Layout (docs/ARCHITECTURE.md, "Episode folders")::

    episode_000123/meta.json           format_version, command, task, object, colour, seed, length, ...
    episode_000123/frames/000000.png   RGB, lossless
    episode_000123/seg/000000.png      uint8 segmentation labels (0 table, 1 robot, 2 target, 3 + j distractor j)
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
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tfa_lightning.core.commands import Command, parse_command
from tfa_lightning.core.files import atomic_folder, write_file

SEG_TARGET = 2  # the named object's label in seg/ (sim.world); distractor j is 3 + j
FORMAT_VERSION = 2  # 2: issue 9 scenes (rivals in the push strip, look-alikes) and seed ranges
STATE_DIM = 8
# The way out of a damaged episode: collect_dataset checks every episode and re-collects the broken ones.
RECOLLECT = "rerun the collect.py (or train.py) command that made this dataset: it re-collects damaged episodes"
NPY_HEADERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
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
    final = Path(root) / name
    T = _check_arrays(final, frames, segs, states, actions)
    with atomic_folder(final) as tmp:
        (tmp / "frames").mkdir()
        (tmp / "seg").mkdir()
        for t in range(T):
            write_file(tmp / "frames" / f"{t:06d}.png", _png(cv2.cvtColor(frames[t], cv2.COLOR_RGB2BGR)))
            write_file(tmp / "seg" / f"{t:06d}.png", _png(segs[t]))
        write_file(tmp / "states.npy", _npy(states))
        write_file(tmp / "actions.npy", _npy(actions))
        full_meta = {**meta, "format_version": FORMAT_VERSION, "length": T,
                     "image_size": [int(frames.shape[1]), int(frames.shape[2])]}
        write_file(tmp / "meta.json", json.dumps(full_meta, indent=1, sort_keys=True).encode())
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
    """A float32 [T, 8] array; its header is checked before numpy reads it, so a damaged or foreign
    file is named as such (numpy's own errors for them talk of pickles)."""
    try:
        with open(path, "rb") as f:
            try:
                shape, fortran, dtype = NPY_HEADERS[np.lib.format.read_magic(f)](f)
            except (KeyError, ValueError, SyntaxError, EOFError, struct.error):
                raise EpisodeError(path, f"not a .npy array file (damaged or replaced): {RECOLLECT}") from None
            if dtype != np.float32 or shape != (T, STATE_DIM):
                raise EpisodeError(path, f"wrong shape/dtype: expected float32 ({T}, {STATE_DIM}), got {dtype} {shape}")
            arr = np.fromfile(f, dtype=dtype)
    except FileNotFoundError:
        raise EpisodeError(path, f"missing file {path.name}: {RECOLLECT}") from None
    if arr.size != T * STATE_DIM:
        raise EpisodeError(path, f"damaged .npy ({arr.size} values after its header, expected "
                                 f"{T * STATE_DIM}): {RECOLLECT}")
    return arr.reshape(shape, order="F" if fortran else "C")


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the empty IEND chunk every encoder ends with
PNG_COLOUR = {"frames": 2, "seg": 0}  # IHDR colour type: 8-bit RGB, 8-bit grey


def _check_png_header(path: Path, kind: str, image_size: tuple[int, int]) -> None:
    """The cheap check of one PNG: signature, size and colour type from its header, and the end chunk
    (a truncated file has none). Decoding (read_png) also catches damage inside the file."""
    with open(path, "rb") as f:
        head = f.read(26)
        f.seek(max(0, os.fstat(f.fileno()).st_size - len(PNG_END)))
        tail = f.read()
    if head[:8] != PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise EpisodeError(path, f"not a PNG file (empty, damaged or replaced): {RECOLLECT}")
    if tail != PNG_END:
        raise EpisodeError(path, f"truncated PNG (no end chunk): {RECOLLECT}")
    width, height = struct.unpack(">II", head[16:24])
    depth, colour = head[24], head[25]
    H, W = image_size
    if (height, width, depth, colour) != (H, W, 8, PNG_COLOUR[kind]):
        expected = (H, W, 3) if kind == "frames" else (H, W)
        raise EpisodeError(path, f"wrong shape/dtype: expected uint8 {expected}, got a {width}x{height} "
                                 f"{depth}-bit PNG of colour type {colour} ({kind} are type {PNG_COLOUR[kind]})")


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
        raise EpisodeError(path, "unreadable PNG (truncated or corrupt): rerun collect.py on this dataset with "
                                 "the same settings and verify=full: it re-collects damaged episodes")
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

    Always checks meta, file presence and counts, the arrays' shapes and dtypes, and each PNG's
    header and end (a truncated or replaced frame); ``decode=True`` also decodes every PNG
    (slower; catches damage inside a file too).
    """
    path = Path(path)
    meta, _, _ = _open(path)
    size = tuple(meta["image_size"])
    for t in range(meta["length"]):
        for kind in ("frames", "seg"):
            _check_png_header(path / kind / f"{t:06d}.png", kind, size)
    if decode:
        read_episode(path, images=True)
    return meta


def read_episode(path: Path | str, images: bool = True, segs: bool = True) -> Episode:
    """Read and validate an episode folder; ``images=False`` skips decoding frames and seg,
    ``segs=False`` only the seg."""
    path = Path(path)
    meta, states, actions = _open(path)
    episode = Episode(path=path, meta=meta, states=states, actions=actions)
    if images:
        T, size = meta["length"], tuple(meta["image_size"])
        episode.frames = np.stack([read_png(path / "frames" / f"{t:06d}.png", "frames", size) for t in range(T)])
        if segs:
            episode.segs = np.stack([read_png(path / "seg" / f"{t:06d}.png", "seg", size) for t in range(T)])
    return episode
