"""Faults and bad input (docs/FAULTS.md): each names the file or value, says what it is and the way out,
the way out works from the command that printed it, and a failed start writes nothing."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch
from conftest import REPO, compose_train
from omegaconf import OmegaConf

from tfa_lightning.core.checkpoints import CheckpointError, MissingCheckpoint, read_checkpoint
from tfa_lightning.core.commands import COMMANDS, VOCAB, commands_for_task
from tfa_lightning.core.files import write_json_atomic
from tfa_lightning.core.pool import WorkerPool
from tfa_lightning.data.manifest import MANIFEST, build_manifest
from tfa_lightning.pipeline import ensure_dataset, given_teacher, resolve_resume
from tfa_lightning.report import tables
from tfa_lightning.rollout.collect import collect_dataset
from tfa_lightning.rollout.evaluate import evaluate

sys.path.insert(0, str(REPO))
from eval import policy_under_test  # noqa: E402

POLICY_HP = {"model": {"name": "tfa", "use_generator": True, "image_size": 64}, "data_info": {"image_size": 64}}
TEACHER_HP = {"model": {"name": "teacher"}, "data_info": {"image_size": 64}}


@pytest.fixture
def ckpts(tmp_path) -> dict[str, Path]:
    """One file of each kind a user may pass where a checkpoint is asked for."""
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    files = {"policy": tmp_path / "run" / "checkpoints" / "last.ckpt", "teacher": tmp_path / "teacher.ckpt",
             "text": tmp_path / "notes.ckpt", "empty": tmp_path / "empty.ckpt", "random": tmp_path / "random.ckpt",
             "truncated": tmp_path / "cut.ckpt", "objects": tmp_path / "objects.ckpt", "plain": tmp_path / "plain.pt"}
    torch.save({"state_dict": {"w": torch.zeros(64)}, "hyper_parameters": POLICY_HP}, files["policy"])
    torch.save({"state_dict": {"w": torch.zeros(3)}, "hyper_parameters": TEACHER_HP}, files["teacher"])
    files["text"].write_text("epoch 3 looked best\n")
    files["empty"].write_bytes(b"")
    files["random"].write_bytes(bytes(range(7, 256)) * 4)
    files["truncated"].write_bytes(files["policy"].read_bytes()[:300])
    torch.save({"state_dict": {}, "hyper_parameters": {"model": Path("x")}}, files["objects"])  # not weights-only
    torch.save({"w": torch.zeros(3)}, files["plain"])
    return files


@pytest.mark.parametrize("which, kind, message", [
    ("missing", "policy", r"ckpt=\S+missing.ckpt does not exist; pass ckpt=PATH of a policy checkpoint"),
    ("folder", "policy", r"is not a policy checkpoint: it is a folder; checkpoint files in it: \S+last.ckpt"),
    ("empty", "policy", r"it is empty \(0 bytes"),
    ("text", "policy", r"it is a text file, starting b'epoch 3"),
    ("random", "policy", "it is a binary file of another format"),
    ("truncated", "policy", "it is a truncated or damaged PyTorch file"),
    ("objects", "policy", "holding Python objects that a safe load refuses"),
    ("plain", "policy", "a PyTorch file without the state_dict and hyper_parameters.model"),
    ("teacher", "policy", r"it is a teacher checkpoint .*model.teacher.ckpt=PATH\); pass ckpt=PATH of a policy"),
    ("policy", "teacher", r"it is a policy checkpoint \(model 'tfa'; a policy is evaluated with python eval.py"),
])
def test_checkpoint_errors_say_what_the_file_is_and_never_suggest_unsafe_loading(ckpts, tmp_path, which, kind,
                                                                                  message):
    path = {"missing": tmp_path / "missing.ckpt", "folder": tmp_path / "run"}.get(which) or ckpts[which]
    with pytest.raises(CheckpointError, match=message) as e:
        read_checkpoint(path, kind, flag="ckpt")
    assert str(path) in str(e.value) and "weights_only" not in str(e.value) and "trust" not in str(e.value)
    assert isinstance(e.value, FileNotFoundError) == (which == "missing")
    assert isinstance(e.value, MissingCheckpoint) == (which == "missing")


def test_each_command_names_its_own_option(ckpts):
    cfg = OmegaConf.create({"ckpt": str(ckpts["text"]), "policy": None})
    with pytest.raises(CheckpointError, match=r"^ckpt=\S+notes.ckpt is not a policy checkpoint"):
        policy_under_test(cfg)  # eval.py
    cfg = compose_train(["model=tfa", "scale=tiny", f"model.teacher.ckpt={ckpts['policy']}", "data_root=/nowhere"])
    with pytest.raises(CheckpointError, match=r"^model.teacher.ckpt=\S+ is not a teacher checkpoint"):
        given_teacher(cfg)  # train.py's teacher
    run = ckpts["policy"].parents[1]
    for overrides, message in [
        (["model=tfa", "scale=tiny", "ckpt_path=last"], r"is a 'tfa' model of 64x64 frames, but this run uses 32x32"),
        (["model=vae", "scale=cpu", "ckpt_path=last"], r"is a 'tfa' checkpoint, but this run is model=vae: pass model=tfa"),
        (["model=tfa", "scale=cpu", f"ckpt_path={ckpts['teacher']}"], r"^ckpt_path=\S+ is not a policy checkpoint"),
    ]:
        with pytest.raises(CheckpointError, match=message):
            resolve_resume(compose_train([*overrides, "data_root=/nowhere"]), run)  # train.py ckpt_path=...
    resume = resolve_resume(compose_train(["model=tfa", "scale=cpu", "ckpt_path=last", "data_root=/nowhere"]), run)
    assert resume.path == ckpts["policy"] and not resume.finished


def test_a_teacher_for_other_data_is_refused_before_any_work_naming_both(tmp_path):
    def teacher(name: str, **info) -> Path:
        hp = {"model": {"name": "teacher"}, "data_info": {"vocab_size": len(VOCAB), "image_size": 64, **info}}
        torch.save({"state_dict": {}, "hyper_parameters": hp}, tmp_path / name)
        return tmp_path / name

    def check(path: Path, *overrides: str) -> Path | None:
        return given_teacher(compose_train(["model=tfa", f"model.teacher.ckpt={path}", "data_root=/nowhere",
                                            *overrides]))

    push = sorted(c.sentence for c in commands_for_task("push"))
    assert check(teacher("push.ckpt", commands=push), "task=push") == tmp_path / "push.ckpt"
    assert check(teacher("all.ckpt", commands=sorted(c.sentence for c in COMMANDS)), "task=pick")  # one for all
    with pytest.raises(ValueError, match=r"push.ckpt: the teacher was never trained on \['pick up the black "
                                         r"dumbbell'.*this run \(task=pick\) uses. Give a teacher of task=pick"):
        check(tmp_path / "push.ckpt", "task=pick")
    with pytest.raises(ValueError, match=r"small.ckpt: a teacher for image size 32, but this run \(task=push, "
                                         r"scale=cpu\) has image size 64"):
        check(teacher("small.ckpt", image_size=32, commands=push))
    with pytest.raises(ValueError, match=f"words.ckpt: a teacher for vocabulary size 7, but .* has vocabulary size "
                                         f"{len(VOCAB)}"):
        check(teacher("words.ckpt", vocab_size=7, commands=push))


def test_resume_messages_name_a_way_out_that_works(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"ckpt_path=last: \S+last.ckpt does not exist; nothing to resume .*"
                                                r"drop ckpt_path to start the run"):
        resolve_resume(compose_train(["model=tfa", "ckpt_path=last", "data_root=/nowhere"]), tmp_path)
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "teacher.ckpt").write_bytes(b"x")
    with pytest.raises(FileExistsError, match="Start a new one with another name=") as e:
        resolve_resume(compose_train(["model=teacher", "data_root=/nowhere"]), tmp_path)
    assert "ckpt_path" not in str(e.value)  # a teacher run cannot be resumed: not offered
    with pytest.raises(ValueError, match="model=teacher runs are not resumed"):
        resolve_resume(compose_train(["model=teacher", "ckpt_path=last", "data_root=/nowhere"]), tmp_path)


def test_results_of_a_killed_write_do_not_block_the_rerun(tmp_path):
    """results.json is written last, so only it says the results are whole."""
    (tmp_path / "results.md").write_text("| half")
    tables.check_free(tmp_path)
    (tmp_path / "results.json").write_text("{}")
    with pytest.raises(FileExistsError, match="results already exist"):
        tables.check_free(tmp_path)


def _tiny_sim() -> dict:
    return OmegaConf.to_container(compose_train(["scale=tiny", "data_root=/nowhere"]).sim, resolve=True)


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("change, message", [
    ({"seed": "abc"}, r"seed='abc': use an integer"),
    ({"seed": 10**15}, r"base seed 1000000000000000 is too large"),
    ({"sim": {"image_size": 0}}, r"sim.image_size=0: use an int >= 8"),
    ({"sim": {"colour_jitter": 1}}, r"unknown sim config keys \['colour_jitter'\]"),
])
def test_bad_collection_settings_fail_before_anything_is_written(tmp_path, workers, change, message):
    """The same message whatever the workers (they never start), and no folder, manifest or lock left."""
    args = {"seed": 0, "sim": _tiny_sim()}
    args.update({k: {**args["sim"], **v} if k == "sim" else v for k, v in change.items()})
    out = tmp_path / "data" / "push_tiny"
    with pytest.raises(ValueError, match=message):
        collect_dataset(out, "push", 2, args["seed"], workers, args["sim"], progress=False)
    assert not (tmp_path / "data").exists()


def test_train_names_its_own_way_out_of_a_dataset_of_other_settings(tmp_path):
    cfg = compose_train(["scale=tiny", f"data_root={tmp_path}", "data.collect_seed=1"])
    root = Path(cfg.data.root)
    root.mkdir()
    settings = {"format_version": 1, "task": "push", "seed": 0, "sim": OmegaConf.to_container(cfg.sim, resolve=True)}
    write_json_atomic(root / MANIFEST, build_manifest(settings, (), 2))
    before = (root / MANIFEST).read_bytes()
    with pytest.raises(FileExistsError, match=r"seed: 0 \(dataset\) vs 1 \(asked\)[\s\S]*another data_root=DIR; "
                                              r"to replace it, pass data_overwrite=true") as e:
        ensure_dataset(cfg)
    assert "overwrite=true" not in str(e.value).replace("data_overwrite=true", "")  # collect.py's spelling is not
    assert (root / MANIFEST).read_bytes() == before and sorted(p.name for p in root.iterdir()) == [MANIFEST]
    assert compose_train(["scale=tiny", "data_overwrite=true"]).data_overwrite is True  # train.py accepts it


def _fail_on_three(job: int) -> int:
    if job == 3:
        raise KeyError(f"job {job} has no episode")  # KeyError quotes its message: the same either way
    return job * job


KILLED_PARENT = """
import os, sys, time
from tfa_lightning.core.pool import WorkerPool
from tfa_lightning.core.files import write_json_atomic
def job(i):
    time.sleep(0.2)
    return os.getpid()
if __name__ == "__main__":
    with WorkerPool(2) as pool:
        pids = set()
        for _, pid in pool.run(job, range(1000)):
            pids.add(pid)
            if len(pids) == 2:
                write_json_atomic(sys.argv[1], sorted(pids))
"""


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_a_killed_parent_takes_its_workers_with_it(tmp_path, how):
    """SIGTERM to a collection or evaluation with workers ends the workers too (they used to go on writing
    episodes into the folder the user was removing), and so does SIGKILL, which runs no shutdown (the
    workers of a killed train.py used to live on, orphaned, at full load)."""
    import os
    import signal
    import subprocess
    import time

    pids_file, script = tmp_path / "pids.json", tmp_path / "collect_like.py"
    script.write_text(KILLED_PARENT)  # a file: spawned workers import the job function from it
    parent = subprocess.Popen([sys.executable, str(script), str(pids_file)])
    deadline = time.time() + 60
    while not pids_file.exists() and time.time() < deadline:
        time.sleep(0.1)
    workers = json.loads(pids_file.read_text())
    parent.send_signal(getattr(signal, how))
    code = parent.wait(timeout=30)

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True

    deadline = time.time() + 30
    while any(alive(p) for p in workers) and time.time() < deadline:
        time.sleep(0.1)
    left = [p for p in workers if alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)  # leave nothing running whatever the outcome
    assert not left, f"workers {left} outlived their parent"
    if how == "SIGTERM":
        assert code == 128 + signal.SIGTERM  # the parent ended as SystemExit(143), through the pool's shutdown


def test_the_sigterm_handler_lives_only_as_long_as_the_workers():
    import signal

    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    with WorkerPool(2) as pool:
        assert [r for _, r in pool.run(_fail_on_three, [2, 4], ordered=True)] == [4, 16]
        assert signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL  # SIGTERM -> SystemExit(143) now
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the program's default again


@pytest.mark.slow
def test_a_worker_error_reaches_the_user_as_with_one_worker():
    errors = {}
    for workers in (1, 2):
        with WorkerPool(workers) as pool:
            assert [r for _, r in pool.run(_fail_on_three, [4, 0, 1, 2], ordered=True)] == [16, 0, 1, 4]
            with pytest.raises(KeyError) as e:
                list(pool.run(_fail_on_three, range(6), describe=lambda j: f"job {j}", ordered=True))
        errors[workers] = e.value
        assert any("while running job 3" in note for note in e.value.__notes__)
    assert str(errors[1]) == str(errors[2]) == "'job 3 has no episode'"

    # A real one: a setting only the workers' policy checks, in an evaluation with two workers.
    spec = {"kind": "random", "mode": "sideways"}
    for workers in (1, 2):
        with pytest.raises(ValueError, match="RandomPolicy mode must be 'uniform' or 'walk', got 'sideways'") as e:
            evaluate(spec, "push", 1, sim=_tiny_sim(), workers=workers, max_steps=2)
        assert any("on seed" in note and "push the" in note for note in e.value.__notes__)  # the episode it came from
