"""The episode DataModule: frame samples for the teacher, windows for the policy (``data.datasets``).

Batches follow docs/ARCHITECTURE.md ("Batches").
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
from torch.utils.data import DataLoader, Dataset

from tfa_lightning.core.commands import COLOUR_CLASSES, OBJECT_CLASSES, VOCAB, parse_command
from tfa_lightning.data.datasets import (
    EpisodeStore,
    FrameDataset,
    WindowDataset,
    check_dagger,
    check_targets,
    collect_command,
    joint_stats,
    open_manifest,
    target_stats,
)


class EpisodeDataModule(L.LightningDataModule):
    """Frames (``mode="frames"``, teacher) or windows (``mode="windows"``, policy) of an episode dataset.

    ``mask_dir``: a mask cache folder (``DIR/masks/<teacher_key>``) holding
    ``episode_xxx.npy``; windows then carry ``masks`` = frames * mask.
    ``commands``: restrict to these commands (sentences or names).
    ``episodes_per_command``, ``collect_seed``, ``collect_workers``, ``expert_noise`` only shape the
    collect.py command suggested when the dataset is missing (they mirror conf/data).
    ``robot_in_labels`` (frames): the white robot arm counts among each scene's objects in the
    teacher's scene-level labels (conf/model/teacher.yaml).
    ``dagger`` (windows): DAgger dataset folders (dagger.py: a policy's own episodes, the expert's labels)
    whose every episode joins the train split; validation stays ``root``'s. With masks, each folder's
    are in ``DIR/masks/<the same key as mask_dir>``.
    """

    def __init__(self, root: str | Path, mode: str = "frames", batch_size: int = 16, window: int = 16,
                 subsample: int = 2, num_workers: int = 0, pin_memory: bool = False, in_memory: bool = False,
                 mask_dir: str | Path | None = None, commands: list[str] | None = None,
                 episodes_per_command: int | None = None, collect_seed: int = 0, collect_workers: int = 2,
                 expert_noise: dict[str, float] | None = None,
                 target_offset: int = 1, window_stride: int | None = None, robot_in_labels: bool = False,
                 targets: str = "absolute", dagger: list[str] | None = None,
                 gripper_offset: int | None = None) -> None:
        super().__init__()
        if mode not in ("frames", "windows"):
            raise ValueError(f"mode={mode!r}: use 'frames' (teacher) or 'windows' (policy)")
        for key, v in (("batch_size", batch_size), ("window", window), ("subsample", subsample),
                       ("target_offset", target_offset), ("window_stride", window_stride or 1)):
            if int(v) < 1:
                raise ValueError(f"data.{key}={v!r}: use an int >= 1")
        self.root = Path(root)
        self.mode, self.batch_size, self.window, self.subsample = mode, int(batch_size), int(window), int(subsample)
        self.num_workers, self.pin_memory, self.in_memory = int(num_workers), bool(pin_memory), bool(in_memory)
        self.target_offset, self.window_stride = int(target_offset), window_stride
        self.gripper_offset = gripper_offset
        self.targets = check_targets(targets, self.target_offset, self.gripper_offset)
        self.robot_in_labels = bool(robot_in_labels)
        self.mask_dir = Path(mask_dir) if mask_dir is not None else None
        self.commands = list(commands) if commands is not None else None
        self.dagger = [Path(d) for d in (dagger or [])]
        self.hint = collect_command(self.root, episodes_per_command, collect_seed, collect_workers, expert_noise)
        self._info: dict[str, Any] | None = None
        self.train_set: Dataset | None = None
        self.val_set: Dataset | None = None

    def setup(self, stage: str | None = None) -> None:
        if self.train_set is not None:
            return
        manifest = open_manifest(self.root, self.hint)
        if self.mask_dir is not None and not self.mask_dir.is_dir():
            raise FileNotFoundError(f"mask cache {self.mask_dir} does not exist: build it with the teacher first")
        split = manifest["split"]
        wanted = None if self.commands is None else {parse_command(c).sentence for c in self.commands}
        if wanted is not None:
            known = {c["sentence"] for c in manifest["commands"]}
            if wanted - known:
                raise ValueError(f"commands {sorted(wanted - known)} are not in the dataset {self.root} "
                                 f"(it has {sorted(known)})")

        def store(names: list[str], root: Path = self.root, mask_dir: Path | None = self.mask_dir) -> EpisodeStore:
            s = EpisodeStore([root / n for n in sorted(names)], self.in_memory, mask_dir,
                             segs=self.mode == "frames")
            if wanted is not None:
                s.keep([k for k, c in enumerate(s.commands) if c.sentence in wanted])
            return s

        train, val = store(split["train"]), store(split["val"])
        self.dagger_info = []
        for root in self.dagger if self.mode == "windows" else []:  # the teacher learns from demonstrations only
            theirs = check_dagger(root, manifest, self.root)
            self.dagger_info.append({"root": str(root), "settings_hash": theirs["settings_hash"],
                                     "episodes": len(theirs["split"]["train"] + theirs["split"]["val"])})
            masks = None if self.mask_dir is None else root / "masks" / self.mask_dir.name
            if masks is not None and not masks.is_dir():
                raise FileNotFoundError(f"data.dagger: {root} has no mask cache {masks.name}: build it with the "
                                        "teacher first (train.py does)")
            train.extend(store(theirs["split"]["train"] + theirs["split"]["val"], root, masks))
        if not train.episodes:
            raise ValueError(f"{self.root}: the train split has no episodes{' for ' + str(self.commands) if wanted else ''}")
        mean, std = joint_stats(train.episodes)
        t_mean, t_std = target_stats(train.episodes, self.target_offset, self.targets, (mean, std))
        if self.mode == "frames":
            self.train_set, self.val_set = (FrameDataset(split_store, self.subsample, self.robot_in_labels)
                                             for split_store in (train, val))
        else:
            self.train_set = WindowDataset(train, self.window, self.subsample, mean, std, self.target_offset,
                                           self.window_stride, self.targets, (t_mean, t_std), self.gripper_offset)
            self.val_set = WindowDataset(val, self.window, self.subsample, mean, std, self.target_offset,
                                         targets=self.targets, target_stats=(t_mean, t_std),
                                         gripper_offset=self.gripper_offset)
            if len(self.train_set) == 0:
                longest = max(e.length for e in train.episodes)
                raise ValueError(f"{self.root}: no episode is long enough for window={self.window} x "
                                 f"subsample={self.subsample} ({(self.window - 1) * self.subsample + 1} steps; "
                                 f"the longest has {longest}): use a shorter data.window or data.subsample")
        self._info = {"vocab_size": len(VOCAB), "n_objects": len(OBJECT_CLASSES), "n_colours": len(COLOUR_CLASSES),
                      "image_size": int(train.image_size[0]), "target_offset": self.target_offset,
                      "joint_stats": {"mean": [float(v) for v in mean], "std": [float(v) for v in std]},
                      "targets": self.targets,
                      "target_stats": {"mean": [float(v) for v in t_mean], "std": [float(v) for v in t_std]},
                      "commands": sorted({c.sentence for c in train.commands}),  # what a teacher trained on
                      **({"gripper_offset": self.gripper_offset} if self.gripper_offset is not None else {}),
                      **({"dagger": self.dagger_info} if self.dagger_info else {})}

    @property
    def data_info(self) -> dict[str, Any]:
        if self._info is None:
            raise RuntimeError("EpisodeDataModule.data_info is available after setup()")
        return self._info

    def _loader(self, dataset: Dataset, train: bool) -> DataLoader:
        return DataLoader(dataset, batch_size=self.batch_size, shuffle=train,
                          drop_last=train and len(dataset) >= self.batch_size, num_workers=self.num_workers,
                          pin_memory=self.pin_memory, persistent_workers=self.num_workers > 0)

    def train_dataloader(self) -> DataLoader:
        self.setup()
        return self._loader(self.train_set, train=True)

    def val_dataloader(self) -> DataLoader:
        self.setup()
        return self._loader(self.val_set, train=False)


def trained_targets(hparams: dict[str, Any]) -> dict[str, Any]:
    """The windows' target settings a policy checkpoint (its ``hparams``) was trained with; checkpoints
    from before ``data.targets`` predicted absolute targets."""
    info = hparams["data_info"]
    return {"target_offset": int(info.get("target_offset", 1)), "targets": info.get("targets", "absolute"),
            "gripper_offset": info.get("gripper_offset")}


def policy_windows(hparams: dict[str, Any], root: str | Path, mask_dir: str | Path | None = None,
                   batch_size: int = 16, subsample: int = 1) -> EpisodeDataModule:
    """The windows DataModule of ``root`` that a policy checkpoint (its ``hparams``) was trained on: its
    context (``model.agent_context``) and target offset (``data_info.target_offset``); ``subsample`` as the
    scale trained (scale=cpu and scale=paper: 1). Set up: its validation windows are the ones the run
    logged its val/ figures on (they tile each episode; the train stride does not change them)."""
    dm = EpisodeDataModule(root, mode="windows", batch_size=batch_size, window=int(hparams["model"]["agent_context"]),
                           subsample=subsample, mask_dir=mask_dir, **trained_targets(hparams))
    dm.setup("fit")
    return dm
