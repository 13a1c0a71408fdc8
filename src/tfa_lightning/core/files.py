"""Files written whole or not at all, and the content hashes that name caches.

Every writer here puts its bytes under a hidden name beside the target (same
file system, so the rename is atomic), fsyncs them and renames over the
target: a reader, or the next run after a kill, sees the old file or the new
one, never half of one. Killed writers leave only hidden ``.NAME.PID.tmp*``
files (or ``TMP_PREFIX`` folders), which their owners clear.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

TMP_PREFIX = ".tmp-"  # folders being written (atomic_folder); collect removes leftovers of killed writers


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)  # makes the rename itself durable
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A hidden temporary path beside ``path`` to write to; renamed over ``path`` when the block ends
    without error, removed when it raises. The suffix is kept, for writers that pick the format by it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_bytes_atomic(path, text.encode())


def write_json_atomic(path: str | Path, data: Any) -> Path:
    return write_text_atomic(path, json.dumps(data, indent=1))


def save_npy_atomic(path: str | Path, array: np.ndarray) -> Path:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return write_bytes_atomic(path, buf.getvalue())


def write_file(path: Path, data: bytes) -> None:
    """Plain write + fsync, for files inside a folder that :func:`atomic_folder` renames as a whole."""
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


@contextmanager
def atomic_folder(final: str | Path) -> Iterator[Path]:
    """A hidden temporary folder beside ``final`` to fill; renamed to ``final`` when the block ends.

    If ``final`` already exists when the block ends (a concurrent writer of the same deterministic
    content won the race), the new copy is discarded and the existing folder kept.
    """
    final = Path(final)
    tmp = final.parent / f"{TMP_PREFIX}{final.name}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    try:
        yield tmp
        try:
            os.rename(tmp, final)
        except OSError:
            if not final.is_dir():
                raise
            shutil.rmtree(tmp, ignore_errors=True)
        _fsync_dir(final.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# ---------------------------------------------------------------- content hashes


def json_bytes(obj: Any) -> bytes:
    """The canonical JSON of ``obj`` (sorted keys), the form every settings hash reads."""
    return json.dumps(obj, sort_keys=True, default=str).encode()


def digest(*parts: bytes | str | Path, algo: str = "sha256", length: int | None = 16) -> str:
    """Hex digest of ``parts`` in order: bytes as they are, str as UTF-8, a Path as its file's contents.

    ``length`` truncates the hex string (None: all of it).
    """
    h = hashlib.new(algo)
    for part in parts:
        if isinstance(part, Path):
            with open(part, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)
        else:
            h.update(part.encode() if isinstance(part, str) else part)
    return h.hexdigest()[:length]
