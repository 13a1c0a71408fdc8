"""Episode folders: round trip, atomic writing, and clear errors for damaged folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tfa_lightning.core.files import TMP_PREFIX
from tfa_lightning.data.episode import (
    FORMAT_VERSION,
    EpisodeError,
    read_episode,
    validate_episode,
    write_episode,
)

META = {"command": "push the blue box from left to right", "task": "push", "object": "box", "colour": "blue",
        "seed": 7, "renderer": "tiny", "distractors": ["red bowl"], "success": True}


def arrays(T: int = 5, size: int = 32, seed: int = 0):
    rng = np.random.default_rng(seed)
    return (rng.integers(0, 256, (T, size, size, 3), dtype=np.uint8), rng.integers(0, 4, (T, size, size), dtype=np.uint8),
            rng.normal(size=(T, 8)).astype(np.float32), rng.normal(size=(T, 8)).astype(np.float32))


@pytest.fixture
def episode(tmp_path) -> Path:
    return write_episode(tmp_path, "episode_000001", *arrays(), META)


def test_round_trip_is_lossless(tmp_path, episode):
    frames, segs, states, actions = arrays()
    e = read_episode(episode)
    np.testing.assert_array_equal(e.frames, frames)
    np.testing.assert_array_equal(e.segs, segs)
    np.testing.assert_array_equal(e.states, states)
    np.testing.assert_array_equal(e.actions, actions)
    assert e.meta["format_version"] == FORMAT_VERSION and e.meta["length"] == 5 and e.meta["image_size"] == [32, 32]
    assert e.command.name == "push_blue_box" and e.index == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_000001"]  # no temp folder left behind
    lean = read_episode(episode, images=False)
    assert lean.frames is None and lean.length == 5
    no_seg = read_episode(episode, segs=False)
    assert no_seg.segs is None
    np.testing.assert_array_equal(no_seg.frames, frames)


def test_failed_write_leaves_nothing(tmp_path):
    bad_meta = {**META, "seed": object()}  # not JSON: fails after every PNG is written
    with pytest.raises(TypeError):
        write_episode(tmp_path, "episode_000002", *arrays(), bad_meta)
    assert list(tmp_path.iterdir()) == []


def test_existing_episode_is_kept(tmp_path, episode):
    write_episode(tmp_path, "episode_000001", *arrays(seed=1), META)  # a racing writer of the same episode
    np.testing.assert_array_equal(read_episode(episode).states, arrays()[2])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(TMP_PREFIX)]


@pytest.mark.parametrize("which, change, message", [
    (0, lambda a: a[:4], "length mismatch: frames has 4 steps"),
    (2, lambda a: a.astype(np.float64), "states must be float32"),
    (3, lambda a: a[:, :7], "actions must be [T, 8]"),
])
def test_bad_arrays_are_refused_before_writing(tmp_path, which, change, message):
    data = list(arrays())
    data[which] = change(data[which])
    with pytest.raises(EpisodeError, match=message.replace("[", r"\[").replace("]", r"\]")) as e:
        write_episode(tmp_path, "episode_000003", *data, META)
    assert e.value.path == tmp_path / "episode_000003"
    assert list(tmp_path.iterdir()) == []


def _damage(path: Path, how: str) -> Path:
    """Damage an episode folder; return the file the error must name."""
    if how == "truncated_png":
        f = path / "frames" / "000002.png"
        f.write_bytes(f.read_bytes()[:40])
    elif how == "missing_actions":
        f = path / "actions.npy"
        f.unlink()
    elif how == "wrong_shape":
        f = path / "states.npy"
        np.save(f, np.zeros((5, 7), np.float32))
    elif how == "missing_frame":
        f = path / "seg"
        (f / "000004.png").unlink()
    elif how == "other_version":
        f = path / "meta.json"
        f.write_text(json.dumps({**json.loads(f.read_text()), "format_version": 99}))
    elif how == "seg_as_rgb":
        f = path / "seg" / "000001.png"
        f.write_bytes((path / "frames" / "000001.png").read_bytes())
    elif how == "random_states":  # e.g. a file overwritten by another program
        f = path / "states.npy"
        f.write_bytes(np.random.default_rng(0).bytes(300))
    elif how == "object_actions":  # a valid .npy of pickled objects: numpy would say "load it unsafely"
        f = path / "actions.npy"
        np.save(f, np.array([{"a": 1}] * 5, dtype=object), allow_pickle=True)
    elif how == "empty_frame":
        f = path / "frames" / "000000.png"
        f.write_bytes(b"")
    elif how == "corrupt_inside":  # header and end intact, pixels damaged: only decoding sees it
        f = path / "frames" / "000003.png"
        data = bytearray(f.read_bytes())
        data[40:-20] = bytes(len(data) - 60)
        f.write_bytes(bytes(data))
    return f


@pytest.mark.parametrize("how, message", [
    ("truncated_png", "truncated PNG"),
    ("empty_frame", "not a PNG file"),
    ("random_states", r"not a .npy array file \(damaged or replaced\): rerun the collect.py"),
    ("object_actions", r"wrong shape/dtype: expected float32 \(5, 8\), got object"),
    ("corrupt_inside", "unreadable PNG"),
    ("missing_actions", "missing file actions.npy"),
    ("wrong_shape", r"wrong shape/dtype: expected float32 \(5, 8\)"),
    ("missing_frame", r"length mismatch: meta says 5 steps; missing \['000004.png'\]"),
    ("other_version", "format_version 99"),
    ("seg_as_rgb", r"wrong shape/dtype: expected uint8 \(32, 32\)"),
])
def test_damaged_episode_names_path_and_problem(episode, how, message):
    bad = _damage(episode, how)
    with pytest.raises(EpisodeError, match=message) as e:
        validate_episode(episode, decode=True)
    assert e.value.path == bad and str(bad) in str(e.value)
    assert "unsafe" not in str(e.value) and "pickle" not in str(e.value)


def test_quick_validation_sees_cut_files_and_decoding_sees_damage_inside(episode):
    truncated = _damage(episode, "truncated_png")
    with pytest.raises(EpisodeError, match="truncated PNG") as e:
        validate_episode(episode)  # the quick check (collect's default): headers and end chunks
    assert e.value.path == truncated
    truncated.write_bytes((episode / "frames" / "000001.png").read_bytes())  # a whole PNG again
    _damage(episode, "corrupt_inside")
    validate_episode(episode)  # header and end intact: the quick check passes
    with pytest.raises(EpisodeError, match="unreadable PNG.*verify=full"):
        validate_episode(episode, decode=True)


@pytest.mark.slow
def test_show_writes_a_contact_sheet_and_a_video(episode, tmp_path):
    import cv2
    import imageio.v3 as iio

    from tfa_lightning.data.show import main

    sheet, mp4 = main([str(episode), "--out", str(tmp_path / "figs" / "demo"), "--frames", "4"])
    assert sheet == tmp_path / "figs" / "demo.png" and cv2.imread(str(sheet)).shape[2] == 3
    video = iio.imread(mp4)
    assert video.shape == (5, 256, 256, 3)  # every step, upscaled
