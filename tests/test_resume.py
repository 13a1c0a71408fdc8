"""A D/G run (tfa: two optimisers, cosine schedule) killed with SIGKILL mid-training and resumed with
ckpt_path=last continues its metrics.csv, steps, learning rate and wandb run; a finished run is left alone."""

from __future__ import annotations

import csv
import hashlib
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import REPO
from test_train import TINY, run_train

EPOCHS = 6
ARGS = ["model=tfa", *TINY, "final_eval.enabled=false", f"model.epochs={EPOCHS}", "model.optim.scheduler=cosine"]
RUN = Path("outputs") / "push-tfa-tiny-seed0"


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _ckpt(path: Path) -> dict | None:
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 - not there yet, or being written
        return None


def _files(run: Path) -> dict[str, tuple[int, str]]:
    """Every file of the run folder but Hydra's own (.hydra/ and the job log, rewritten by every call)."""
    return {str(p.relative_to(run)): (p.stat().st_mtime_ns, hashlib.sha1(p.read_bytes()).hexdigest())
            for p in run.rglob("*") if p.is_file() and p.parts[len(run.parts)] not in (".hydra", "train.log")}


@pytest.mark.slow
def test_killed_tfa_run_resumes_its_metrics_steps_lr_and_wandb_run(push_dataset, data_root, tmp_path):
    run = tmp_path / RUN
    env = dict(os.environ, TFA_DATA_ROOT=str(data_root), TFA_TORCH_THREADS="1", WANDB_MODE="offline")
    proc = subprocess.Popen([sys.executable, str(REPO / "train.py"), *ARGS], cwd=tmp_path, env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline, killed = time.time() + 600, None
    while killed is None:
        assert proc.poll() is None, f"train.py ended before it was killed: {proc.stderr.read().decode()[-3000:]}"
        assert time.time() < deadline, "no checkpoint of epoch 1 within 600 s"
        ckpt = _ckpt(run / "checkpoints" / "last.ckpt")
        if ckpt is not None and ckpt["epoch"] >= 1:
            os.killpg(proc.pid, signal.SIGKILL)  # train.py and its workers, somewhere in a later epoch
            killed = ckpt
        time.sleep(0.05)
    proc.wait()
    killed = _ckpt(run / "checkpoints" / "last.ckpt")  # what is on disk after the kill
    k = killed["epoch"]
    assert 1 <= k < EPOCHS - 1, f"killed after epoch {k}: not mid-training"
    before = _rows(run / "csv" / "metrics.csv")
    wandb_id = (run / "wandb_id.txt").read_text().strip()

    run_train([*ARGS, "ckpt_path=last"], tmp_path, data_root)
    final = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    assert final["epoch"] == EPOCHS - 1
    assert final["global_step"] == killed["global_step"] // (k + 1) * EPOCHS  # 2 per batch, continued
    assert [s["last_epoch"] for s in final["lr_schedulers"]] == [EPOCHS, EPOCHS]

    rows = _rows(run / "csv" / "metrics.csv")
    last_kept = max(i for i, r in enumerate(before) if r["val/action_mse"] and int(r["epoch"]) == k)
    assert rows[:last_kept + 1] == before[:last_kept + 1]  # the history up to the checkpoint, as it was
    train_rows = [r for r in rows if r["train/loss_g"]]
    steps = [int(r["step"]) for r in train_rows]
    assert steps == sorted(set(steps)), "duplicate or out-of-order training steps"
    assert sorted({int(r["epoch"]) for r in train_rows}) == list(range(EPOCHS))
    assert [int(r["epoch"]) for r in rows if r["val/action_mse"]] == list(range(EPOCHS))  # one validation per epoch
    lr0 = float(rows[0]["lr-Adam"])
    lrs = [float(r["lr-Adam"]) for r in rows if r["lr-Adam"]]
    assert lrs == pytest.approx([lr0 * (1 + math.cos(math.pi * e / EPOCHS)) / 2 for e in range(EPOCHS)])
    assert [float(r["lr-Adam-1"]) for r in rows if r["lr-Adam-1"]] == pytest.approx(lrs)  # both optimisers

    assert (run / "wandb_id.txt").read_text().strip() == wandb_id
    runs = sorted(p.name for p in (run / "wandb").glob("offline-run-*"))
    assert len(runs) == 2 and all(r.endswith(f"-{wandb_id}") for r in runs)  # one wandb run, two sessions

    files = _files(run)
    again = run_train([*ARGS, "ckpt_path=last"], tmp_path, data_root)
    assert "holds a finished run" in again.stdout + again.stderr and "nothing changed" in again.stdout + again.stderr
    assert _files(run) == files  # no file of the run touched (metrics.csv is not deleted)
