"""Collection: a complete, deterministic, resumable dataset that is never overwritten silently."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.core.files import TMP_PREFIX
from tfa_lightning.core.seeds import train_seed
from tfa_lightning.data.episode import read_episode, validate_episode
from tfa_lightning.data.manifest import MANIFEST, ManifestError, read_manifest
from tfa_lightning.rollout.collect import collect_dataset

REPO = Path(__file__).resolve().parents[1]
N = 2  # episodes per command
# clean demonstrations (scale=cpu collects DART ones by default), as the in-process collections below
OVERRIDES = ["task=push", f"episodes_per_command={N}", "seed=0", "sim.image_size=32", "expert_noise.std=0", "progress=false"]


@pytest.fixture(scope="module")
def sim() -> dict:
    """conf/collect.yaml's sim config at 32 x 32, exactly what `python collect.py sim.image_size=32` uses."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name="collect", overrides=OVERRIDES)
    return OmegaConf.to_container(cfg.sim, resolve=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory, sim) -> tuple[Path, dict]:
    """One uninterrupted collection with one worker (in-process)."""
    out = tmp_path_factory.mktemp("collect") / "push"
    return out, collect_dataset(out, "push", N, 0, 1, sim, progress=False)


def _episodes(root: Path) -> list[str]:
    return sorted(p.name for p in root.glob("episode_*"))


@pytest.mark.slow
def test_reference_dataset_is_complete_and_named_by_command_and_attempt(reference):
    out, summary = reference
    manifest = read_manifest(out)
    names = _episodes(out)
    assert len(names) == N * 4 and sorted(manifest["split"]["train"] + manifest["split"]["val"]) == names
    assert json.loads((out / "collect_summary.json").read_text()) == summary
    for c in commands_for_task("push"):
        row = summary["per_command"][c.name]
        assert row["saved"] == row["succeeded"] == N and row["attempted"] >= N and row["in_dataset"] == N
        assert manifest["counts"][c.name] == {"episodes": N, "train": N - 1, "val": 1}
    for name in names:
        e = read_episode(out / name)
        ci, attempt = divmod(e.index, 10_000)
        assert COMMANDS[ci].sentence == e.meta["command"] and e.meta["seed"] == train_seed(0, ci, attempt)
        assert e.meta["success"] and e.frames.shape == (e.length, 32, 32, 3) and e.meta["renderer"] in ("tiny", "egl")
        assert (e.segs[0] == 1).any() and (e.segs[0] == 2).any()  # labels kept: robot and target in view


@pytest.mark.slow
def test_killed_collection_resumes_to_the_same_dataset(reference, sim, tmp_path):
    ref, _ = reference
    out = tmp_path / "push"
    proc = subprocess.Popen([sys.executable, "collect.py", *OVERRIDES, "workers=2", f"out={out}"], cwd=REPO,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not any(out.glob("episode_*")):
        assert proc.poll() is None, f"collect.py ended before it was killed: {proc.stderr.read().decode()[-2000:]}"
        assert time.time() < deadline, "no episode appeared within 120 s"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the entry point, its forkserver and both workers, mid-episode
    proc.wait()
    left = _episodes(out)
    assert 0 < len(left) < N * 4
    for name in left:  # whatever is visible is whole
        validate_episode(out / name, decode=True)
    with pytest.raises(ManifestError, match="did not finish"):
        read_manifest(out)
    (out / f"{TMP_PREFIX}episode_060001-1-deadbeef" / "frames").mkdir(parents=True)  # a killed writer's leftover

    summary = collect_dataset(out, "push", N, 0, 2, sim, progress=False)
    assert sum(v["reused"] for v in summary["per_command"].values()) == len(left)
    assert summary["leftovers_removed"] >= 1 and not list(out.glob(f"{TMP_PREFIX}*"))
    assert _episodes(out) == _episodes(ref)
    assert read_manifest(out)["split"] == read_manifest(ref)["split"]
    for name in _episodes(ref):  # same seeds, same episodes, whatever the workers and the kill
        a, b = read_episode(ref / name), read_episode(out / name)
        assert a.meta == b.meta
        for key in ("frames", "segs", "states", "actions"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=f"{name} {key}")


def test_other_settings_are_refused(reference, sim):
    out, _ = reference
    before = (out / MANIFEST).read_text()
    with pytest.raises(FileExistsError, match=r"seed: 0 \(dataset\) vs 1 \(asked\)[\s\S]*overwrite=true"):
        collect_dataset(out, "push", N, 1, 1, sim, progress=False)
    with pytest.raises(FileExistsError, match=r"sim.image_size: 32 \(dataset\) vs 48 \(asked\)"):
        collect_dataset(out, "push", N, 0, 1, {**sim, "image_size": 48}, progress=False)
    with pytest.raises(FileExistsError, match=r"task: 'push' \(dataset\) vs 'pick' \(asked\)"):
        collect_dataset(out, "pick", N, 0, 1, sim, progress=False)
    assert (out / MANIFEST).read_text() == before


def test_a_pick_dataset_of_an_older_expert_is_refused(reference, sim, tmp_path):
    """Pick datasets record the pick expert's version (its wrist yaw changed in version 2); one without
    it was collected by the older expert and is refused, naming the key, instead of mixed with new
    demonstrations. Push datasets keep their settings."""
    from tfa_lightning.data.manifest import settings_hash
    from tfa_lightning.sim.expert import PICK_EXPERT_VERSION

    src, _ = reference
    assert "pick_expert" not in read_manifest(src)["settings"]
    out = tmp_path / "old_pick"
    shutil.copytree(src, out)
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["settings"]["task"] = "pick"  # as an older collect.py wrote a pick dataset
    manifest["settings_hash"] = settings_hash(manifest["settings"])
    (out / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(FileExistsError, match=rf"pick_expert: '<unset>' \(dataset\) vs {PICK_EXPERT_VERSION} \(asked\)"):
        collect_dataset(out, "pick", N, 0, 1, sim, progress=False)


def test_folder_that_is_not_a_dataset_is_refused(tmp_path, sim):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not a dataset made by collect.py"):
        collect_dataset(tmp_path, "push", 1, 0, 1, sim, progress=False)
    assert [p.name for p in tmp_path.iterdir() if p.name != ".collect.lock"] == ["notes.txt"]


def test_fewer_then_more_episodes_reuse_the_folder(reference, sim, tmp_path):
    out = tmp_path / "push"
    shutil.copytree(reference[0], out)
    small = collect_dataset(out, "push", 1, 0, 1, sim, progress=False)
    assert small["attempted"] == 0
    first = {}
    for name in reversed(_episodes(out)):
        first[name[:10]] = name  # episode_CC...: the lowest attempt of each command CC
    assert read_manifest(out)["split"] == {"train": sorted(first.values()), "val": []}
    again = collect_dataset(out, "push", N, 0, 1, sim, progress=False)
    assert again["attempted"] == 0 and read_manifest(out)["split"] == read_manifest(reference[0])["split"]
    stamp = [(out / f).stat().st_mtime_ns for f in (MANIFEST, "collect_summary.json")]
    collect_dataset(out, "push", N, 0, 1, sim, progress=False)  # a no-op rerun (train.py's check) writes nothing
    assert [(out / f).stat().st_mtime_ns for f in (MANIFEST, "collect_summary.json")] == stamp


def test_a_second_run_waits_for_the_collection_writing_the_folder(reference, sim, tmp_path):
    """Two runs started together on one dataset (a sweep, or train.py beside collect.py): the
    second waits for the lock, then finds the dataset complete, instead of failing."""
    import fcntl
    import threading

    out = tmp_path / "push"
    shutil.copytree(reference[0], out)
    result: dict = {}
    with open(out / ".collect.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # the "other" collection
        waiter = threading.Thread(target=lambda: result.update(collect_dataset(out, "push", N, 0, 1, sim,
                                                                               progress=False)))
        waiter.start()
        waiter.join(timeout=3.0)
        assert waiter.is_alive() and not result  # still waiting while the lock is held
    waiter.join(timeout=60.0)
    assert not waiter.is_alive() and result["attempted"] == 0  # then it checked the complete dataset


@pytest.mark.slow
def test_overwrite_replaces_the_dataset(reference, sim, tmp_path):
    out = tmp_path / "push"
    shutil.copytree(reference[0], out)
    (out / "masks" / "key").mkdir(parents=True)  # a mask cache of the old episodes must go too
    collect_dataset(out, "push", 1, 3, 1, sim, progress=False, overwrite=True)
    manifest = read_manifest(out)
    assert manifest["settings"]["seed"] == 3 and not (out / "masks").exists()
    assert _episodes(out) == sorted(manifest["split"]["train"]) and len(_episodes(out)) == 4
    for name in _episodes(out):
        e = read_episode(out / name, images=False)
        assert e.meta["seed"] == train_seed(3, *divmod(e.index, 10_000))


def _hashes(root: Path) -> dict[str, str]:
    """sha1 of every file of every episode folder, by path: the dataset's content."""
    return {str(p.relative_to(root)): hashlib.sha1(p.read_bytes()).hexdigest()
            for p in sorted(root.glob("episode_*/**/*")) if p.is_file()}


@pytest.mark.slow
def test_damaged_episodes_are_recollected_from_their_seeds(reference, sim, tmp_path):
    ref, _ = reference
    out = tmp_path / "push"
    shutil.copytree(ref, out)
    a, b, c, d = _episodes(out)[:4]
    cut = out / a / "frames" / "000003.png"
    cut.write_bytes(cut.read_bytes()[:50])  # a truncated frame
    (out / b / "seg" / "000001.png").unlink()  # a deleted one
    (out / c / "states.npy").write_bytes(np.random.default_rng(0).bytes(200))  # overwritten with junk

    summary = collect_dataset(out, "push", N, 0, 1, sim, progress=False)
    assert sorted(summary["damaged"]) == [a, b, c] and summary["attempted"] == 3
    assert "truncated PNG" in summary["damaged"][a] and "not a .npy array file" in summary["damaged"][c]
    assert _hashes(out) == _hashes(ref)  # the same dataset as the undamaged collection
    assert read_manifest(out) == read_manifest(ref)

    inside = out / d / "frames" / "000002.png"  # damage inside a frame: header and end intact
    data = bytearray(inside.read_bytes())
    data[40:-20] = bytes(len(data) - 60)
    inside.write_bytes(bytes(data))
    assert collect_dataset(out, "push", N, 0, 1, sim, progress=False)["damaged"] == {}  # the quick check
    full = collect_dataset(out, "push", N, 0, 1, sim, progress=False, verify="full")
    assert list(full["damaged"]) == [d] and "unreadable PNG" in full["damaged"][d]
    assert _hashes(out) == _hashes(ref)


@pytest.mark.parametrize("choice", [[], ["scale=paper"], ["scale=tiny"], ["scale=cpu", "experiment=paper"],
                                    ["task=pick", "expert_noise.std=0"]], ids=lambda c: " ".join(c) or "default")
def test_collect_py_makes_the_dataset_train_py_expects(choice):
    """The same choices give collect.py's out, count, seed and DART noise as train.py's data config (so a
    dataset collected by hand is the one train.py reads, not refused as other settings)."""
    from conftest import compose_train
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        collect = compose(config_name="collect", overrides=[*choice, "data_root=/nowhere"])
    data = compose_train([("data." + c if c.startswith("expert_noise") else c) for c in choice] + ["data_root=/nowhere"]).data
    noise = OmegaConf.to_container(collect.expert_noise, resolve=True)
    assert (collect.out, collect.episodes_per_command, collect.seed, noise) == (
        data.root, data.episodes_per_command, data.collect_seed, OmegaConf.to_container(data.expert_noise, resolve=True))
    assert noise["std"] == (0.02 if not choice else 0.0)  # DART by default (experiment=cpu), clean otherwise
