"""The one checkpoint reader: safe (``weights_only``), and it says what a wrong file is.

train.py saves plain hyper-parameters (``model``, ``data_info``) with every
module, so a tfa-lightning checkpoint loads with ``weights_only=True``. A file
that does not is not one of ours, and loading it unsafely is never the way
out: the errors here name the file, say what it is (missing, a folder, empty,
not a checkpoint, a teacher where a policy is needed or the reverse, a model
of another kind or image size) and what to pass instead, under the option
name (``flag``) of the command that asked.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

TEACHER = "teacher"  # conf/model/teacher.yaml's name
POLICY_SWITCH = "use_generator"  # every policy config has the switches of conf/model/_policy_base.yaml
ZIP_MAGIC = b"PK\x03\x04"  # torch.save's format since torch 1.6
PICKLE_MAGIC = b"\x80"  # the legacy format starts with a pickle protocol opcode

# What a file of each kind is for; the second half of most messages.
USES = {
    "policy": "a policy checkpoint (python train.py model=tfa, or another policy model, writes "
              "outputs/<name>/checkpoints/*.ckpt)",
    "teacher": "a teacher checkpoint (python train.py model=teacher writes outputs/<name>/checkpoints/teacher.ckpt; "
               "the one train.py trains for a policy is <data.root>/teachers/<key>/teacher.ckpt)",
}
ELSEWHERE = {
    "policy": "a policy is evaluated with python eval.py ckpt=PATH or resumed with train.py ckpt_path=PATH",
    "teacher": "a teacher is given to a policy run as python train.py model=tfa model.teacher.ckpt=PATH",
}


class CheckpointError(ValueError):
    """A checkpoint that cannot be used here; the message names the file, what it is and what to pass."""


class MissingCheckpoint(CheckpointError, FileNotFoundError):
    pass


def model_kind(model: dict[str, Any]) -> str | None:
    """"teacher" | "policy" | None for a checkpoint's ``hyper_parameters.model``."""
    return TEACHER if model.get("name") == TEACHER else "policy" if POLICY_SWITCH in model else None


def _looks_like_text(head: bytes) -> bool:
    try:
        text = head.decode()
    except UnicodeDecodeError:
        return False
    return all(c.isprintable() or c.isspace() for c in text)


def _folder_hint(path: Path) -> str:
    found = sorted(p for p in path.rglob("*.ckpt") if p.is_file())[:4]
    return f"; checkpoint files in it: {', '.join(map(str, found))}" if found else "; it holds no .ckpt file"


def _load(path: Path, flag: str, kind: str, map_location: Any) -> dict[str, Any]:
    """The checkpoint dict, or a CheckpointError that describes the file (never torch's advice)."""
    wanted = f"pass {flag}=PATH of {USES[kind]}"
    not_one = f"{flag}={path} is not a {kind} checkpoint:"
    if not path.exists():
        raise MissingCheckpoint(f"{flag}={path} does not exist; {wanted}")
    if path.is_dir():
        raise CheckpointError(f"{not_one} it is a folder{_folder_hint(path)}; {wanted}")
    with open(path, "rb") as f:
        head = f.read(64)
    if not head:
        raise CheckpointError(f"{not_one} it is empty (0 bytes: a save or copy that was cut short); {wanted}")
    if not head.startswith((ZIP_MAGIC, PICKLE_MAGIC)):
        what = "a text file" if _looks_like_text(head) else "a binary file of another format"
        raise CheckpointError(f"{not_one} it is {what}, starting {head[:16]!r}, not a PyTorch file; {wanted}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch's message advises an unsafe load: say what it means instead
        if isinstance(e, RuntimeError) and "zip archive" in str(e) or isinstance(e, EOFError):
            raise CheckpointError(f"{not_one} it is a truncated or damaged PyTorch file (a save or copy cut "
                                  f"short); {wanted}") from None
        raise CheckpointError(f"{not_one} it is a PyTorch file holding Python objects that a safe load refuses "
                              f"({type(e).__name__}): not saved by this package's train.py; {wanted}") from None
    hp = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    if not isinstance(hp, dict) or not isinstance(hp.get("model"), dict) or "state_dict" not in ckpt:
        raise CheckpointError(f"{not_one} it is a PyTorch file without the state_dict and hyper_parameters.model "
                              f"that train.py saves; {wanted}")
    return ckpt


def read_checkpoint(path: str | Path, kind: str, flag: str = "ckpt", model: str | None = None,
                    image_size: int | None = None, map_location: Any = "cpu") -> dict[str, Any]:
    """The checkpoint at ``path``, loaded safely and checked to hold a ``kind`` ("policy" | "teacher").

    ``model`` also requires that model name (a resumed run), ``image_size`` that frame size.
    ``flag`` is the option the user gave the path with; the messages name it.
    """
    if kind not in USES:
        raise ValueError(f"kind={kind!r}: use one of {sorted(USES)}")
    path = Path(path).expanduser()
    ckpt = _load(path, flag, kind, map_location)
    hp = ckpt["hyper_parameters"]
    name = hp["model"].get("name")
    found = model_kind(hp["model"])
    if found != kind:
        what = f"a {found} checkpoint (model {name!r}; {ELSEWHERE[found]})" if found else f"a model {name!r} of unknown kind"
        raise CheckpointError(f"{flag}={path} is not a {kind} checkpoint: it is {what}; pass {flag}=PATH of "
                              f"{USES[kind]}")
    if kind == "policy" and "data_info" not in hp:
        raise CheckpointError(f"{flag}={path} is a {name!r} checkpoint without data_info (joint statistics): "
                              f"it was saved by an older version; train it again")
    if model is not None and name != model:
        raise CheckpointError(f"{flag}={path} is a {name!r} checkpoint, but this run is model={model}: "
                              f"pass model={name}, or a checkpoint of model={model}")
    if image_size is not None:
        size = (hp.get("data_info") or {}).get("image_size", hp["model"].get("image_size"))
        if size is not None and int(size) != int(image_size):
            raise CheckpointError(f"{flag}={path} is a {name!r} model of {size}x{size} frames, but this run uses "
                                  f"{image_size}x{image_size} (sim.image_size, set by scale=): pass the scale it was "
                                  f"trained with, or a checkpoint of this image size")
    return ckpt
