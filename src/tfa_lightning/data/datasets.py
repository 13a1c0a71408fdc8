"""Torch datasets over episode folders: frame samples for the teacher, windows for the policy.

Batches follow docs/ARCHITECTURE.md ("Batches"). Only the small per-step
vectors (states, actions) of every episode are held in memory; PNGs are
decoded when a sample is drawn (each sample touches just the frames it
returns, so nothing is decoded twice in an epoch), unless ``in_memory``.

Windows (policy): ``window`` steps taken every ``subsample``-th recorded step.
Per subsample offset the windows tile the episode and the last one is aligned
with its end, so every frame is seen once per epoch per offset (``window_stride`` <
``window``: overlapping training windows). ``targets[t]`` is the action sent
``target_offset - 1`` steps after frame t (1: the action taken at frame t, the next
joint angles), or with ``targets="delta"`` that action minus ``states[t]``, the joints
measured at frame t; each normalised with its own train-split statistics. With ``gripper_offset``
the gripper's value is taken that many steps on instead (absolute targets only): the arm's targets
can lead by 0.5 s while the close is learned from the frames that show the hand at the object.
Frames (teacher): every ``subsample``-th frame of every episode.
"""

from __future__ import annotations

import re
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from tfa_lightning.core.commands import COMMANDS, ROBOT, VOCAB, Command, absent_target, scene_object, scene_words
from tfa_lightning.core.images import uint8_to_unit
from tfa_lightning.data.episode import SEG_TARGET, Episode, EpisodeError, read_episode, read_png
from tfa_lightning.data.manifest import MANIFEST, ManifestError, read_manifest

MASK_LRU = 16  # mask files kept mapped per worker
STD_FLOOR = 1e-3  # a joint that never moves (e.g. the gripper in push) must not blow up when normalised
# What a policy's motor net predicts: the expert's joint target itself (the paper) or the target minus the
# joints measured at the frame (beyond the paper; rollout/agent.py adds the measured joints back)
TARGETS = ("absolute", "delta")


def collect_command(root: Path | str, episodes_per_command: int | None = None, seed: int = 0,
                    workers: int = 2, expert_noise: dict[str, float] | None = None) -> str:
    """The collect.py command line that makes the dataset ``root`` (task and scale read from a
    ``<task>_<scale>`` folder name, as train.py names datasets)."""
    root = Path(root).resolve()
    m = re.fullmatch(r"(push|pick|all)_(\w+)", root.name)
    task, scale = (m.group(1), m.group(2)) if m else ("push", "cpu")
    n = f" episodes_per_command={episodes_per_command}" if episodes_per_command else ""
    noise = ""
    if expert_noise and float(expert_noise.get("std", 0)):
        noise = f" expert_noise.std={expert_noise['std']} expert_noise.corr={expert_noise.get('corr', 0.9)}"
    if expert_noise and float(expert_noise.get("miss") or 0):
        noise += f" expert_noise.miss={expert_noise['miss']}"
    return f"python collect.py task={task} scale={scale}{n} seed={seed} workers={workers}{noise} out={root}"


def open_manifest(root: Path, hint: str) -> dict[str, Any]:
    if not (root / MANIFEST).exists():
        raise FileNotFoundError(f"no dataset at {root} (missing {MANIFEST}); make it with:\n  {hint}")
    try:
        return read_manifest(root)
    except ManifestError as e:
        raise ManifestError(f"{e}\n  {hint}") from None


def check_dagger(root: Path, demos: dict[str, Any], demos_root: Path) -> dict[str, Any]:
    """The manifest of the DAgger folder ``root`` (``data.dagger``), checked against the demonstrations'
    (``demos``, of ``demos_root``): the same task and frames, and scenes of another base seed."""
    hint = f"make it with: python dagger.py ckpt=POLICY.ckpt out={root}"
    theirs = open_manifest(root, hint)
    s, d = theirs["settings"], demos["settings"]
    if "dagger" not in s:
        raise ManifestError(f"data.dagger: {root} is a dataset of demonstrations, not of DAgger episodes "
                            f"(its settings have no 'dagger'); {hint}")
    for key in ("task", "sim"):
        if s.get(key) != d.get(key):
            raise ManifestError(f"data.dagger: {root} has {key}={s.get(key)!r}, but the demonstrations "
                                f"{demos_root} have {d.get(key)!r}; {hint} and the demonstrations' settings")
    if s.get("seed") == d.get("seed"):
        raise ManifestError(f"data.dagger: {root} was rolled out on the demonstrations' own scenes (seed "
                            f"{s.get('seed')}, as {demos_root}); make it with another seed=...")
    return theirs


class EpisodeStore:
    """The episodes of one split: meta, states and actions in memory, images decoded on demand
    (``in_memory``: frames decoded once here, and the seg too where ``segs``; the policy's windows
    never read the seg)."""

    def __init__(self, paths: list[Path], in_memory: bool, mask_dir: Path | None, segs: bool = True) -> None:
        self.episodes = [read_episode(p, images=in_memory, segs=segs) for p in paths]
        self.commands: list[Command] = [e.command for e in self.episodes]
        self.mask_dirs: list[Path | None] = [mask_dir] * len(self.episodes)  # per episode: stores of two datasets merge
        self._masks: OrderedDict[Path, np.ndarray] = OrderedDict()
        sizes = {tuple(e.meta["image_size"]) for e in self.episodes}
        if len(sizes) > 1:
            raise EpisodeError(paths[0].parent, f"episodes have different image sizes {sorted(sizes)}")
        self.image_size: tuple[int, int] = sizes.pop() if sizes else (0, 0)

    def keep(self, indices: list[int]) -> None:
        """Only these episodes, in this order."""
        self.episodes = [self.episodes[k] for k in indices]
        self.commands = [self.commands[k] for k in indices]
        self.mask_dirs = [self.mask_dirs[k] for k in indices]

    def extend(self, other: EpisodeStore) -> None:
        """Append ``other``'s episodes (another dataset folder: DAgger's), each with its own mask folder."""
        if other.episodes and self.episodes and other.image_size != self.image_size:
            raise EpisodeError(other.episodes[0].path.parent, f"episodes of {other.image_size} px, but "
                                                              f"{self.episodes[0].path.parent} has {self.image_size}")
        self.episodes += other.episodes
        self.commands += other.commands
        self.mask_dirs += other.mask_dirs

    def frame(self, i: int, t: int) -> np.ndarray:
        e = self.episodes[i]
        if e.frames is not None:
            return e.frames[t]
        return read_png(e.path / "frames" / f"{t:06d}.png", "frames", self.image_size)

    def seg(self, i: int, t: int) -> np.ndarray:
        e = self.episodes[i]
        if e.segs is not None:
            return e.segs[t]
        return read_png(e.path / "seg" / f"{t:06d}.png", "seg", self.image_size)

    def mask(self, i: int, steps: np.ndarray) -> np.ndarray:
        e = self.episodes[i]
        path = self.mask_dirs[i] / f"{e.name}.npy"
        if path not in self._masks:  # a small LRU per worker: mapped mask files, reused across windows
            if len(self._masks) >= MASK_LRU:
                self._masks.popitem(last=False)
            self._masks[path] = _open_masks(path, e.length, self.image_size)
        self._masks.move_to_end(path)
        return self._masks[path][steps]

    def __getstate__(self) -> dict[str, Any]:  # workers start with an empty LRU (memmaps do not pickle well)
        return {**self.__dict__, "_masks": OrderedDict()}


def _open_masks(path: Path, T: int, size: tuple[int, int]) -> np.ndarray:
    try:
        masks = np.load(path, mmap_mode="r", allow_pickle=False)
    except FileNotFoundError:
        raise EpisodeError(path, "missing mask file: the mask cache is incomplete; rebuild it with the teacher") from None
    except (ValueError, OSError) as e:
        raise EpisodeError(path, f"unreadable mask file ({e}); rebuild the mask cache") from None
    if masks.dtype != np.uint8 or masks.shape != (T, *size):
        raise EpisodeError(path, f"wrong shape/dtype: expected uint8 {(T, *size)}, got {masks.dtype} {masks.shape}; "
                                 f"rebuild the mask cache")
    return masks


def _command_keys(c: Command) -> dict[str, torch.Tensor]:
    return {"tokens": torch.from_numpy(c.tokens()), "bow": torch.from_numpy(c.bag_of_words()),
            "object": torch.tensor(c.object_id), "colour": torch.tensor(c.colour_id),
            "command": torch.tensor(COMMANDS.index(c))}


class FrameDataset(Dataset):
    """Frame samples for the teacher: one item per (episode, step).

    Each item also carries every command of the dataset as an *absent* query
    (``neg_tokens`` [N, L], ``neg_target`` and ``neg_weight`` [N, |V|], N = the
    dataset's commands): the word target of
    :func:`~tfa_lightning.core.commands.absent_target` where the command's object
    is not in this episode's scene (its meta), weight 0 where it is; and as a *present* query
    (``pos_target`` = the command's bag of words, ``pos_weight`` 1) where its object is in the
    scene, so every object of the scene is asked for, not only the commanded one; ``scene_words``
    (and its weight) [|V|]: the content words some object of the scene says
    (:func:`~tfa_lightning.core.commands.scene_words`). For evaluation only, like
    ``target_mask``: ``lookalike_mask``, the pixels of the other objects of the target's colour
    (the red bubble wrap beside the red bowl), where a teacher that finds colours, not objects, looks.
    ``robot_in_labels``: the white robot arm counts among every scene's objects (:data:`~tfa_lightning.core.commands.ROBOT`).
    """

    def __init__(self, store: EpisodeStore, subsample: int, robot_in_labels: bool = False) -> None:
        self.store = store
        self.items = [(i, t) for i, e in enumerate(store.episodes) for t in range(0, e.length, subsample)]
        queries = sorted(set(store.commands), key=lambda c: c.sentence)
        self.neg_tokens = torch.from_numpy(np.stack([c.tokens() for c in queries])) if queries else None
        self.absent: list[tuple[torch.Tensor, torch.Tensor]] = []  # per episode: (target, weight) [N, |V|]
        self.present: list[tuple[torch.Tensor, torch.Tensor]] = []  # per episode: (bow, weight) [N, |V|]
        self.scene: list[tuple[torch.Tensor, ...]] = []  # per episode: the words its objects say (target, weight)
        self.lookalikes: list[list[int]] = []  # per episode: the seg labels of objects coloured like the target
        for e, c in zip(store.episodes, store.commands):
            try:
                present = [(c.colour, c.object)] + [scene_object(d) for d in e.meta.get("distractors", [])]
            except ValueError as err:
                raise EpisodeError(e.path, f"meta.json distractors: {err}") from None
            # distractor j has seg label 3 + j (sim.world); evaluation only, like target_mask
            self.lookalikes.append([3 + j for j, (colour, _) in enumerate(present[1:]) if colour == c.colour])
            labelled = present + [ROBOT] * robot_in_labels
            rows = [absent_target(q, labelled) for q in queries]  # all weight 0 where q's object is present
            self.absent.append((torch.from_numpy(np.stack([t for t, _ in rows])),
                                torch.from_numpy(np.stack([w for _, w in rows]))))
            self.scene.append(tuple(torch.from_numpy(a) for a in scene_words(labelled)))
            here = [(q.colour, q.object) in present for q in queries]
            self.present.append((torch.from_numpy(np.stack([q.bag_of_words() for q in queries])),
                                 torch.tensor(here, dtype=torch.float32)[:, None].expand(-1, len(VOCAB)).contiguous()))

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, idx: int) -> dict[str, torch.Tensor]:
        i, t = self.items[idx]
        target, weight = self.absent[i]
        pos_target, pos_weight = self.present[i]
        seg = self.store.seg(i, t)
        return {"frame": torch.from_numpy(uint8_to_unit(self.store.frame(i, t))), **_command_keys(self.store.commands[i]),
                "target_mask": torch.from_numpy(seg == SEG_TARGET), "lookalike_mask": torch.from_numpy(np.isin(seg, self.lookalikes[i])),
                "episode": torch.tensor(self.store.episodes[i].index), "step": torch.tensor(t),
                "neg_tokens": self.neg_tokens, "neg_target": target, "neg_weight": weight,
                "pos_target": pos_target, "pos_weight": pos_weight,
                "scene_words": self.scene[i][0], "scene_words_weight": self.scene[i][1]}


def target_steps(steps: np.ndarray, length: int, target_offset: int) -> np.ndarray:
    """The steps whose action the expert sent ``target_offset`` steps on from ``steps`` (1: the next
    joint angles), clipped at the episode's end.

    Targets further ahead keep a learned policy from stalling: a 0.1 s target differs
    from the current pose by less than the policy's error, so "stay" becomes a fixed point.
    """
    return np.minimum(steps + target_offset - 1, length - 1)


def window_targets(actions: np.ndarray, steps: np.ndarray, target_offset: int,
                   gripper_offset: int | None = None) -> np.ndarray:
    """The expert's actions that label the frames at ``steps``: ``target_offset`` steps on (:func:`target_steps`),
    the gripper (the last value) ``gripper_offset`` steps on when given."""
    target = actions[target_steps(steps, len(actions), target_offset)]
    if gripper_offset is not None:
        target = target.copy()
        target[:, 7] = actions[target_steps(steps, len(actions), gripper_offset), 7]
    return target


def window_starts(T: int, window: int, subsample: int, stride: int | None = None) -> list[int]:
    """First recorded steps of the windows of an episode of T steps (see the module docstring).

    ``stride`` (in subsampled steps, default ``window``: tiles) < window gives overlapping
    windows, so the policy is trained from a zero LSTM state at many more phases of the task.
    """
    span = (window - 1) * subsample + 1
    step = (stride or window) * subsample
    starts: list[int] = []
    for o in range(min(subsample, T - span + 1)):
        last = o + (T - span - o) // subsample * subsample
        tiles = list(range(o, last + 1, step))
        starts += tiles if tiles[-1] == last else [*tiles, last]
    return starts


class WindowDataset(Dataset):
    """Window samples for the policy: ``window`` subsampled consecutive steps of one episode."""

    def __init__(self, store: EpisodeStore, window: int, subsample: int, mean: np.ndarray, std: np.ndarray,
                 target_offset: int = 1, stride: int | None = None, targets: str = "absolute",
                 target_stats: tuple[np.ndarray, np.ndarray] | None = None, gripper_offset: int | None = None) -> None:
        """``mean``, ``std``: the joint statistics that normalise ``states`` (and absolute targets);
        ``target_stats``: the (mean, std) that normalise delta targets (:func:`target_stats`)."""
        self.store, self.window, self.subsample = store, window, subsample
        self.target_offset, self.targets = target_offset, check_targets(targets, target_offset, gripper_offset)
        self.gripper_offset = gripper_offset
        self.mean, self.std = mean.astype(np.float32), std.astype(np.float32)
        t_mean, t_std = (mean, std) if target_stats is None else target_stats
        self.t_mean, self.t_std = np.asarray(t_mean, np.float32), np.asarray(t_std, np.float32)
        self.items = [(i, s) for i, e in enumerate(store.episodes)
                      for s in window_starts(e.length, window, subsample, stride)]

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, idx: int) -> dict[str, torch.Tensor]:
        i, start = self.items[idx]
        e = self.store.episodes[i]
        steps = start + self.subsample * np.arange(self.window)
        frames = uint8_to_unit(np.stack([self.store.frame(i, int(t)) for t in steps]))
        target = window_targets(e.actions, steps, self.target_offset, self.gripper_offset)
        if self.targets == "delta":
            target = target - e.states[steps]
        sample = {"frames": torch.from_numpy(frames), **_command_keys(self.store.commands[i]),
                  "states": torch.from_numpy((e.states[steps] - self.mean) / self.std),
                  "targets": torch.from_numpy((target - self.t_mean) / self.t_std)}
        if self.store.mask_dirs[i] is not None:
            mask = self.store.mask(i, steps).astype(np.float32) * (1 / 255)
            sample["masks"] = torch.from_numpy(frames * mask[:, None])
            sample["mask"] = torch.from_numpy(mask)  # the mask itself: where m' must match m (masked_rec)
        return sample


def joint_stats(episodes: list[Episode]) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of the 8 joint values over the states and actions of ``episodes`` (the train split)."""
    values = np.concatenate([np.concatenate([e.states, e.actions]) for e in episodes]).astype(np.float64)
    return values.mean(0), np.maximum(values.std(0), STD_FLOOR)


def check_targets(targets: str, target_offset: int = 1, gripper_offset: int | None = None) -> str:
    """``targets`` if it is one of TARGETS and can act with ``target_offset`` (and ``gripper_offset``): the agent
    sends the measured joints plus a delta at every step, so a delta k steps ahead would move the arm about k
    times as fast as the expert (session 28: with k = 5 the arm left the frame in every validation episode)."""
    if targets not in TARGETS:
        raise ValueError(f"data.targets={targets!r}: use one of {list(TARGETS)}")
    if targets == "delta" and int(target_offset) != 1:
        raise ValueError(f"data.targets=delta with data.target_offset={target_offset}: a delta target is sent "
                         "from the measured joints at every step, so it must be the next one: set data.target_offset=1")
    if gripper_offset is not None:
        if isinstance(gripper_offset, bool) or not isinstance(gripper_offset, int) or gripper_offset < 1:
            raise ValueError(f"data.gripper_offset={gripper_offset!r}: use an int >= 1 (steps on), or null: the "
                             "gripper's target as far on as the joints' (data.target_offset)")
        if targets == "delta":
            raise ValueError("data.gripper_offset with data.targets=delta: the gripper's own offset is for absolute "
                             "targets (a delta is the next step's already): set data.gripper_offset=null")
    return targets


def target_stats(episodes: list[Episode], target_offset: int, targets: str,
                 joints: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of what the motor net predicts over ``episodes`` (the train split): ``joints``
    (:func:`joint_stats`) for absolute targets; for delta targets, those of the target ``target_offset``
    steps on minus the joints at each step (offset 1: :func:`check_targets`). A delta's std is its own, a
    fraction of the joints' spread: normalised by the joints' std, motion would be a small part of every target."""
    if check_targets(targets, target_offset) == "absolute":
        return joints
    deltas = np.concatenate([e.actions[target_steps(np.arange(e.length), e.length, target_offset)] - e.states
                             for e in episodes]).astype(np.float64)
    return deltas.mean(0), np.maximum(deltas.std(0), STD_FLOOR)


def action_floors(episodes: list[Episode], target_offset: int,
                  gripper_offset: int | None = None) -> tuple[float, float]:
    """Two floors for a policy's action error (rad^2, the mean over the 8 values) on ``episodes``: copying the
    measured joints (a policy that stands still) and predicting the mean target (:func:`window_targets`)."""
    a = np.concatenate([window_targets(e.actions, np.arange(e.length), target_offset, gripper_offset)
                        for e in episodes])
    s = np.concatenate([e.states for e in episodes])
    return float(((a - s) ** 2).mean()), float(((a - a.mean(0)) ** 2).mean())
