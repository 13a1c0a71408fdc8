"""EpisodeDataModule: batches per the contract, lined up with the raw episode files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from tfa_lightning.core.commands import (
    COMMANDS,
    CONTENT_INDEX,
    MAX_TOKENS,
    ROBOT,
    VOCAB,
    WORD_INDEX,
    absent_target,
    parse_command,
    scene_object,
    scene_words,
)
from tfa_lightning.data.datasets import window_starts
from tfa_lightning.data.episode import EpisodeError, read_episode
from tfa_lightning.data.manifest import read_manifest
from tfa_lightning.lit.datamodule import EpisodeDataModule


def _raw(root: Path, split: str) -> list:
    return [read_episode(root / n) for n in read_manifest(root)["split"][split]]


def _copy(dataset: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(dataset, tmp_path / dataset.name))


@pytest.mark.parametrize("T, window, subsample", [(20, 4, 2), (21, 4, 2), (9, 3, 3), (7, 4, 2), (5, 4, 2), (30, 1, 1)])
def test_windows_cover_every_step(T, window, subsample):
    starts = window_starts(T, window, subsample)
    span = (window - 1) * subsample + 1
    assert len(starts) == len(set(starts)) and all(0 <= s and s + span <= T for s in starts)
    assert (0 in starts) == (T >= span)
    covered = {s + subsample * i for s in starts for i in range(window)}
    offsets = max(0, min(subsample, T - span + 1))  # subsample phases that fit one window
    assert covered == {t for t in range(T) if t % subsample < offsets}


def test_missing_dataset_names_the_collect_command(tmp_path):
    root = tmp_path / "push_tiny"
    dm = EpisodeDataModule(root, episodes_per_command=2, collect_seed=0, collect_workers=1)
    with pytest.raises(FileNotFoundError) as e:
        dm.setup()
    assert str(root) in str(e.value)
    assert (f"python collect.py task=push scale=tiny episodes_per_command=2 seed=0 workers=1 out={root}"
            in str(e.value))


@pytest.mark.slow
def test_frame_samples_match_the_raw_files(push_dataset):
    dm = EpisodeDataModule(push_dataset, mode="frames", batch_size=4, subsample=2)
    dm.setup()
    train = _raw(push_dataset, "train")
    assert len(dm.train_set) == sum(len(range(0, e.length, 2)) for e in train)
    batch = next(iter(dm.val_dataloader()))
    assert batch["frame"].shape == (4, 3, 32, 32) and batch["frame"].dtype == torch.float32
    assert batch["tokens"].shape == (4, MAX_TOKENS) and batch["bow"].shape == (4, len(VOCAB))
    assert batch["target_mask"].dtype == torch.bool and batch["object"].dtype == torch.int64
    episodes = {e.index: e for e in _raw(push_dataset, "val")}
    for k in range(4):
        e, t = episodes[int(batch["episode"][k])], int(batch["step"][k])
        np.testing.assert_allclose(batch["frame"][k].permute(1, 2, 0).numpy(), e.frames[t] / 127.5 - 1, atol=1e-6)
        np.testing.assert_array_equal(batch["target_mask"][k].numpy(), e.segs[t] == 2)
        np.testing.assert_array_equal(batch["tokens"][k].numpy(), e.command.tokens())
        assert int(batch["object"][k]) == e.command.object_id and int(batch["colour"][k]) == e.command.colour_id
        assert COMMANDS[int(batch["command"][k])] == e.command
        # the look-alikes: the distractors of the target's colour, by their seg labels 3 + j
        same = [3 + j for j, d in enumerate(e.meta["distractors"]) if scene_object(d)[0] == e.command.colour]
        np.testing.assert_array_equal(batch["lookalike_mask"][k].numpy(), np.isin(e.segs[t], same))


def test_absent_target_silences_only_the_words_no_present_object_says():
    blue_box = parse_command("push the blue box from left to right")
    target, weight = absent_target(blue_box, [("red", "bowl"), ("black", "dumbbell")])
    assert target.sum() == 0 and set(np.flatnonzero(weight)) == {WORD_INDEX["blue"], WORD_INDEX["box"]}
    # A QR box in view may say "box", a blue ring "blue": those words are left free (weight 0).
    _, weight = absent_target(blue_box, [("black-and-white", "qr box"), ("blue", "ring")])
    assert weight.sum() == 0
    # Scene-level labels name the placed objects: with no white object, "white" is silenced too,
    # gripper or not; counted among them (robot_in_labels), the white robot arm leaves "white" free.
    white_plate = parse_command("push the white plate from left to right")
    _, weight = absent_target(white_plate, [("red", "bowl")])
    assert set(np.flatnonzero(weight)) == {WORD_INDEX["white"], WORD_INDEX["plate"]}
    _, weight = absent_target(white_plate, [("red", "bowl"), ROBOT])
    assert set(np.flatnonzero(weight)) == {WORD_INDEX["plate"]}
    assert scene_words([("red", "bowl")])[0][WORD_INDEX["white"]] == 0
    assert scene_words([("red", "bowl"), ROBOT])[0][WORD_INDEX["white"]] == 1
    assert scene_object("black-and-white qr box") == ("black-and-white", "qr box")
    # The region detector's bag: every colour and object word, 1 where some object in view says it.
    target, weight = scene_words([("red", "bowl"), ("black-and-white", "qr box")])
    assert set(np.flatnonzero(target)) == {WORD_INDEX[w] for w in ("red", "bowl", "black", "and", "white", "qr", "box")}
    assert set(np.flatnonzero(weight)) == set(CONTENT_INDEX) and weight[WORD_INDEX["push"]] == 0
    with pytest.raises(ValueError, match="green frog"):
        scene_object("green frog")


@pytest.mark.parametrize("robot_in_labels", [False, True])
def test_frame_samples_ask_every_command_absent_and_present(push_dataset, robot_in_labels):
    dm = EpisodeDataModule(push_dataset, mode="frames", batch_size=1, subsample=1, robot_in_labels=robot_in_labels)
    dm.setup()
    episodes = {e.index: e for e in _raw(push_dataset, "train")}
    commands = sorted({e.command for e in episodes.values()}, key=lambda c: c.sentence)
    silenced = named = 0.0
    for k in range(0, len(dm.train_set), 7):
        item = dm.train_set[k]
        e = episodes[int(item["episode"])]
        present = [(e.command.colour, e.command.object)] + [scene_object(d) for d in e.meta["distractors"]]
        labelled = present + [ROBOT] * robot_in_labels
        assert item["neg_tokens"].shape == (len(commands), MAX_TOKENS)
        np.testing.assert_array_equal(item["scene_words"].numpy(), scene_words(labelled)[0])
        rows = zip(item["neg_tokens"], item["neg_target"], item["neg_weight"], item["pos_target"], item["pos_weight"])
        for q, (tokens, target, weight, pos_target, pos_weight) in enumerate(rows):
            np.testing.assert_array_equal(tokens.numpy(), commands[q].tokens())
            if (commands[q].colour, commands[q].object) in present:
                assert weight.sum() == 0  # asked for an object in view: nothing to silence
                assert bool((pos_weight == 1).all())  # ... but all its words to name
                np.testing.assert_array_equal(pos_target.numpy(), commands[q].bag_of_words())
                named += 1
            else:
                assert pos_weight.sum() == 0
                want_target, want_weight = absent_target(commands[q], labelled)
                np.testing.assert_array_equal(weight.numpy(), want_weight)
                np.testing.assert_array_equal(target.numpy(), want_target)
                silenced += float(weight.sum())
    assert silenced > 0 and named > 0


def test_windows_line_up_frames_with_next_step_targets(push_dataset):
    dm = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, subsample=2)
    dm.setup()
    mean, std = (np.array(dm.data_info["joint_stats"][k], np.float32) for k in ("mean", "std"))
    val = _raw(push_dataset, "val")
    items = dm.val_set.items
    assert sum(start == 0 for _, start in items) == len(val)  # one window from step 0 per episode
    for idx in range(0, len(items), 5):
        i, start = items[idx]
        e, sample = val[i], dm.val_set[idx]
        steps = start + 2 * np.arange(4)
        np.testing.assert_allclose(sample["frames"].permute(0, 2, 3, 1).numpy(), e.frames[steps] / 127.5 - 1, atol=1e-6)
        # targets[t]: the action taken at frame t, i.e. the joint targets sent after seeing it
        np.testing.assert_allclose(sample["targets"].numpy() * std + mean, e.actions[steps], atol=1e-5)
        np.testing.assert_allclose(sample["states"].numpy() * std + mean, e.states[steps], atol=1e-5)
    batch = next(iter(dm.train_dataloader()))
    assert batch["frames"].shape == (2, 4, 3, 32, 32) and batch["states"].shape == batch["targets"].shape == (2, 4, 8)
    assert "masks" not in batch
    assert batch["frames"].min() >= -1 and batch["frames"].max() <= 1


def test_joint_stats_come_from_the_train_split_only(push_dataset, tmp_path):
    root = _copy(push_dataset, tmp_path)
    train = _raw(root, "train")
    values = np.concatenate([np.concatenate([e.states, e.actions]) for e in train]).astype(np.float64)
    dm = EpisodeDataModule(root, mode="windows", window=4)
    dm.setup()
    info = dm.data_info
    np.testing.assert_allclose(info["joint_stats"]["mean"], values.mean(0), rtol=1e-6)
    np.testing.assert_allclose(info["joint_stats"]["std"], np.maximum(values.std(0), 1e-3), rtol=1e-6)
    json.dumps(info)  # plain types: goes into checkpoints' hyperparameters
    assert info["image_size"] == 32 and info["vocab_size"] == len(VOCAB)
    for name in read_manifest(root)["split"]["val"]:  # wildly different val joints change nothing
        np.save(root / name / "states.npy", np.load(root / name / "states.npy") * 10 + 5)
    again = EpisodeDataModule(root, mode="windows", window=4)
    again.setup()
    assert again.data_info == info


def test_masks_are_the_frames_times_the_cached_mask(push_dataset, tmp_path):
    root = _copy(push_dataset, tmp_path)
    mask_dir = root / "masks" / "teacher_abc"
    mask_dir.mkdir(parents=True)
    rng = np.random.default_rng(0)
    names = read_manifest(root)["split"]["train"] + read_manifest(root)["split"]["val"]
    for name in names:
        T = read_episode(root / name, images=False).length
        np.save(mask_dir / f"{name}.npy", rng.integers(0, 256, (T, 32, 32), dtype=np.uint8))
    dm = EpisodeDataModule(root, mode="windows", window=3, subsample=2, mask_dir=mask_dir)
    dm.setup()
    i, start = dm.val_set.items[1]
    sample = dm.val_set[1]
    mask = np.load(mask_dir / f"{dm.val_set.store.episodes[i].name}.npy")[start + 2 * np.arange(3)] / 255.0
    np.testing.assert_allclose(sample["masks"].numpy(), sample["frames"].numpy() * mask[:, None], atol=1e-6)
    (mask_dir / f"{dm.val_set.store.episodes[i].name}.npy").unlink()
    fresh = EpisodeDataModule(root, mode="windows", window=3, subsample=2, mask_dir=mask_dir)
    fresh.setup()
    with pytest.raises(EpisodeError, match="missing mask file") as e:
        fresh.val_set[1]
    assert e.value.path == mask_dir / f"{dm.val_set.store.episodes[i].name}.npy"


def test_corrupt_episodes_name_their_path(push_dataset, tmp_path):
    root = _copy(push_dataset, tmp_path)
    train = read_manifest(root)["split"]["train"]
    png = root / train[0] / "frames" / "000000.png"
    png.write_bytes(png.read_bytes()[:50])
    dm = EpisodeDataModule(root, mode="frames", batch_size=1)
    dm.setup()  # lazy: pixels are checked when drawn
    with pytest.raises(EpisodeError, match="unreadable PNG") as e:
        dm.train_set[0]
    assert e.value.path == png
    (root / train[1] / "actions.npy").unlink()
    with pytest.raises(EpisodeError, match="missing file actions.npy") as e:
        EpisodeDataModule(root, mode="frames").setup()
    assert e.value.path == root / train[1] / "actions.npy"


def test_in_memory_workers_and_command_filter_give_the_same_samples(push_dataset):
    box = "push the blue box from left to right"
    lazy = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, commands=[box])
    loaded = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, commands=["push_blue_box"],
                               in_memory=True, num_workers=1)
    lazy.setup()
    loaded.setup()
    assert {c.sentence for c in lazy.train_set.store.commands} == {box}
    a, b = next(iter(lazy.val_dataloader())), next(iter(loaded.val_dataloader()))
    assert loaded.val_dataloader().persistent_workers
    for key in a:
        torch.testing.assert_close(a[key], b[key], msg=key)
    held = loaded.train_set.store.episodes[0]  # windows never read the seg: only the frames are held
    assert held.frames is not None and held.segs is None
    lazy_frames = EpisodeDataModule(push_dataset, mode="frames", batch_size=3, commands=[box])
    held_frames = EpisodeDataModule(push_dataset, mode="frames", batch_size=3, commands=[box], in_memory=True)
    lazy_frames.setup()
    held_frames.setup()
    assert held_frames.val_set.store.episodes[0].segs is not None
    a, b = next(iter(lazy_frames.val_dataloader())), next(iter(held_frames.val_dataloader()))
    for key in a:
        torch.testing.assert_close(a[key], b[key], msg=key)  # target_mask comes from the seg
    with pytest.raises(ValueError, match="not in the dataset"):
        EpisodeDataModule(push_dataset, commands=["pick up the red bowl"]).setup()


def test_target_offset_and_window_stride(push_dataset):
    """target_offset k: targets[t] is the action sent k - 1 steps after frame t (clipped at the end);
    window_stride s < window: overlapping training windows starting every s steps."""
    tiled = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, subsample=1)
    dm = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, subsample=1, target_offset=3,
                           window_stride=1)
    tiled.setup()
    dm.setup()
    train = _raw(push_dataset, "train")
    assert len(dm.train_set) == sum(e.length - 3 for e in train) > 3 * len(tiled.train_set)
    assert len(dm.val_set) == len(tiled.val_set)  # validation keeps the tiles
    mean, std = (np.array(dm.data_info["joint_stats"][k], np.float32) for k in ("mean", "std"))
    assert dm.data_info["target_offset"] == 3
    for idx in (0, len(dm.train_set) - 1):
        i, start = dm.train_set.items[idx]
        e = train[i]
        want = e.actions[np.minimum(start + np.arange(4) + 2, e.length - 1)]
        np.testing.assert_allclose(dm.train_set[idx]["targets"].numpy() * std + mean, want, atol=1e-5)
    with pytest.raises(ValueError, match="target_offset"):
        EpisodeDataModule(push_dataset, mode="windows", target_offset=0)


def test_gripper_offset_labels_the_gripper_nearer_than_the_joints(pick_dataset):
    """gripper_offset g: the gripper's target is the action sent g - 1 steps after frame t while the joints'
    is target_offset - 1 steps after; recorded in data_info. On pick it moves the close to later frames (a
    policy trained at one offset of 5 closed 3 cm from the object: session 34). Bad values are refused."""
    dm = EpisodeDataModule(pick_dataset, mode="windows", batch_size=2, window=4, subsample=1, target_offset=5,
                           window_stride=1, gripper_offset=1)
    dm.setup()
    assert dm.data_info["gripper_offset"] == 1 and dm.data_info["target_offset"] == 5
    mean, std = (np.array(dm.data_info["joint_stats"][k], np.float32) for k in ("mean", "std"))
    train, moved = _raw(pick_dataset, "train"), 0
    for idx in range(len(dm.train_set)):
        i, start = dm.train_set.items[idx]
        e, steps = train[i], start + np.arange(4)
        want = e.actions[np.minimum(steps + 4, e.length - 1)].copy()
        moved += int(np.any(want[:, 7] != e.actions[steps, 7]))
        want[:, 7] = e.actions[steps, 7]
        np.testing.assert_allclose(dm.train_set[idx]["targets"].numpy() * std + mean, want, atol=1e-5)
    assert moved > 0, "no window holds the close: the test shows nothing"
    same = EpisodeDataModule(pick_dataset, mode="windows", batch_size=2, window=4, subsample=1, target_offset=5)
    same.setup()
    assert "gripper_offset" not in same.data_info  # null: as far on as the joints (older checkpoints alike)
    with pytest.raises(ValueError, match=r"data.gripper_offset=0: use an int >= 1"):
        EpisodeDataModule(pick_dataset, mode="windows", gripper_offset=0)
    with pytest.raises(ValueError, match=r"data.gripper_offset with data.targets=delta"):
        EpisodeDataModule(pick_dataset, mode="windows", targets="delta", gripper_offset=1)


def test_the_cpu_experiment_labels_picks_gripper_nearer_and_every_other_setting_as_far_as_the_joints():
    """data.gripper_offset comes from the experiment and, at cpu, from the task: pick's close 2 steps on
    (session 34: 15.8 -> 28.3% on one object), push and task=all as far on as the joints; the paper's and
    tiny's settings never set it."""
    from conftest import compose_train

    def offset(*overrides):
        return compose_train(["data_root=/nowhere", *overrides]).data.gripper_offset

    assert offset("task=pick") == 3 and offset("task=pick", "scale=cpu") == 3
    assert offset("task=push") is None and offset("task=all") is None
    assert offset("task=pick", "experiment=paper") is None and offset("task=pick", "scale=tiny") is None
    assert offset("task=push", "data.gripper_offset=2") == 2  # a command line override still wins


def test_delta_targets_are_the_target_minus_the_measured_joints_with_their_own_stats(push_dataset):
    """targets=delta: targets[t] is the action sent at frame t minus the joints measured at frame t,
    normalised by the train split's delta statistics (not the joints'); data_info records both. A delta
    further ahead is refused: sent from the measured joints at every step, it would speed the arm up."""
    absolute = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, subsample=1)
    dm = EpisodeDataModule(push_dataset, mode="windows", batch_size=2, window=4, subsample=1, targets="delta")
    absolute.setup()
    dm.setup()
    info = dm.data_info
    assert info["targets"] == "delta" and absolute.data_info["targets"] == "absolute"
    assert absolute.data_info["target_stats"] == absolute.data_info["joint_stats"] == info["joint_stats"]
    train = _raw(push_dataset, "train")
    deltas = np.concatenate([e.actions - e.states for e in train])
    np.testing.assert_allclose(info["target_stats"]["mean"], deltas.mean(0), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(info["target_stats"]["std"], np.maximum(deltas.std(0), 1e-3), rtol=1e-4)
    assert (np.array(info["target_stats"]["std"])[:7] < np.array(info["joint_stats"]["std"])[:7]).all()
    mean, std = (np.array(info["target_stats"][k], np.float32) for k in ("mean", "std"))
    j_mean, j_std = (np.array(info["joint_stats"][k], np.float32) for k in ("mean", "std"))
    for idx in (0, len(dm.train_set) - 1):
        i, start = dm.train_set.items[idx]
        e, sample = train[i], dm.train_set[idx]
        steps = start + np.arange(4)
        want = e.actions[steps] - e.states[steps]
        np.testing.assert_allclose(sample["targets"].numpy() * std + mean, want, atol=1e-5)
        np.testing.assert_allclose(sample["states"].numpy() * j_std + j_mean, e.states[steps], atol=1e-5)
    with pytest.raises(ValueError, match=r"data.targets='relative': use one of \['absolute', 'delta'\]"):
        EpisodeDataModule(push_dataset, mode="windows", targets="relative")
    with pytest.raises(ValueError, match="data.targets=delta with data.target_offset=5.*set data.target_offset=1"):
        EpisodeDataModule(push_dataset, mode="windows", targets="delta", target_offset=5)
    from tfa_lightning.data.datasets import action_floors
    copy, mean = action_floors(train, 3)  # a stand-still policy's error is the delta's second moment
    ahead = np.concatenate([e.actions[np.minimum(np.arange(e.length) + 2, e.length - 1)] for e in train])
    np.testing.assert_allclose(copy, ((ahead - np.concatenate([e.states for e in train])) ** 2).mean(), rtol=1e-6)
    np.testing.assert_allclose(mean, ahead.var(0).mean(), rtol=1e-5)
    assert action_floors(train, 1)[0] < copy  # the next target is nearer the joints than one 0.3 s on
