"""The dataset manifest: what a dataset folder holds and how it was made.

``DIR/manifest.json`` carries the format version, the vocabulary and tag
classes the episodes were labelled with, the commands, per-command counts, the
train/val split by episode name, and the collection settings with their hash.
collect.py writes it at the start (``complete: false``, so a resumed run can
check it is continuing the same dataset) and again when the dataset is whole.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tfa_lightning.core.commands import COLOUR_CLASSES, COMMANDS, OBJECT_CLASSES, VOCAB, Command
from tfa_lightning.core.files import digest, json_bytes
from tfa_lightning.data.episode import FORMAT_VERSION

MANIFEST = "manifest.json"
VAL_FRACTION = 0.1


class ManifestError(ValueError):
    """A missing, unreadable or incompatible manifest; the message says what to do."""


def settings_hash(settings: dict[str, Any]) -> str:
    """Short stable hash of the settings that determine the episodes' content."""
    return digest(json_bytes(settings))


def split_episodes(names: list[str], fraction: float = VAL_FRACTION) -> tuple[list[str], list[str]]:
    """Deterministic (train, val) split of one command's episodes.

    About ``fraction`` go to val, at least one when there are two or more; which
    ones is fixed by a hash of the name, so the split does not depend on the
    order episodes finished in.
    """
    if len(names) < 2:
        return sorted(names), []
    n_val = max(1, round(fraction * len(names)))
    by_hash = sorted(names, key=lambda n: digest(n, length=None))
    val = set(by_hash[:n_val])
    return sorted(n for n in names if n not in val), sorted(val)


def build_manifest(settings: dict[str, Any], commands: tuple[Command, ...], episodes_per_command: int,
                   episodes: dict[str, list[str]] | None = None) -> dict[str, Any]:
    """The manifest dict; ``episodes`` (command name -> episode names) None means collection is under way."""
    manifest: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "complete": episodes is not None,
        "vocab": list(VOCAB),
        "object_classes": list(OBJECT_CLASSES),
        "colour_classes": list(COLOUR_CLASSES),
        "commands": [{"index": COMMANDS.index(c), "name": c.name, "sentence": c.sentence, "task": c.task,
                      "object": c.object, "colour": c.colour} for c in commands],
        "episodes_per_command": episodes_per_command,
        "settings": settings,
        "settings_hash": settings_hash(settings),
    }
    if episodes is not None:
        train: list[str] = []
        val: list[str] = []
        counts = {}
        for c in commands:
            tr, va = split_episodes(episodes.get(c.name, []))
            train += tr
            val += va
            counts[c.name] = {"episodes": len(tr) + len(va), "train": len(tr), "val": len(va)}
        manifest["counts"] = counts
        manifest["split"] = {"train": sorted(train), "val": sorted(val)}
    return manifest


def read_manifest(root: Path | str, complete: bool = True) -> dict[str, Any]:
    """Read and check ``root/manifest.json``; ``complete`` also requires a finished collection."""
    path = Path(root) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise ManifestError(f"{path}: missing dataset manifest (no dataset at {root})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ManifestError(f"{path}: unreadable manifest ({e}); recollect with overwrite=true") from None
    if manifest.get("format_version") != FORMAT_VERSION:
        raise ManifestError(f"{path}: format_version {manifest.get('format_version')!r}, this code reads "
                            f"{FORMAT_VERSION}: recollect the dataset (collect.py ... overwrite=true)")
    for key, ours in (("vocab", VOCAB), ("object_classes", OBJECT_CLASSES), ("colour_classes", COLOUR_CLASSES)):
        if tuple(manifest.get(key, ())) != ours:
            raise ManifestError(f"{path}: the dataset's {key} differs from this code's "
                                f"({manifest.get(key)} vs {list(ours)}): recollect it")
    if complete and not manifest.get("complete"):
        raise ManifestError(f"{path}: the collection of this dataset did not finish; rerun the same "
                            f"collect.py command to complete it")
    return manifest
