"""Shared fixtures: a tiny real dataset collected once per test session with the real expert."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("WANDB_MODE", "offline")
os.environ.setdefault("WANDB_SILENT", "true")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"


def compose_train(overrides: list[str]):
    """conf/train.yaml composed as train.py would, with hydra's runtime values filled in."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="train", overrides=overrides, return_hydra_config=True)


@pytest.fixture(scope="session")
def data_root(tmp_path_factory) -> Path:
    """A data root shared by the session; datasets inside are named <task>_<scale> like train.py's."""
    return tmp_path_factory.mktemp("data")


def _collect(data_root: Path, task: str, episodes_per_command: int | None = None) -> Path:
    from omegaconf import OmegaConf

    from tfa_lightning.rollout.collect import collect_dataset

    cfg = compose_train([f"task={task}", "scale=tiny", f"data_root={data_root}"])
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    n = int(episodes_per_command or cfg.data.episodes_per_command)
    out = data_root / (f"{task}_tiny" if episodes_per_command is None else f"{task}_tiny_{n}")
    collect_dataset(out=out, task=task, episodes_per_command=n, seed=int(cfg.data.collect_seed),
                    workers=1, sim=sim, progress=False)
    return out


@pytest.fixture(scope="session")
def push_dataset(data_root) -> Path:
    """2 expert demonstrations of each push command at 32 x 32 (scale=tiny), as train.py would make them."""
    return _collect(data_root, "push")


@pytest.fixture(scope="session")
def push_dataset_4(data_root) -> Path:
    """4 demonstrations of each push command at 32 x 32: the least from which the teacher generalises
    to unseen scenes (with 2, one training scene per command, it memorises the scene instead)."""
    return _collect(data_root, "push", episodes_per_command=4)


@pytest.fixture(scope="session")
def pick_dataset(data_root) -> Path:
    """2 expert demonstrations of each of the six pick commands at 32 x 32 (one per command in each split)."""
    return _collect(data_root, "pick")


@pytest.fixture(scope="session")
def all_dataset(data_root) -> Path:
    """2 expert demonstrations of each of the ten commands at 32 x 32 (task=all): the only task whose
    commands name one object twice (pick and push the red bowl, the white plate)."""
    return _collect(data_root, "all")


@pytest.fixture(scope="module")
def env():
    """A 32 x 32 TabletopEnv for a test module (test_env, test_expert), closed after it."""
    from tfa_lightning.sim.env import TabletopEnv

    e = TabletopEnv(sim={"image_size": 32})
    yield e
    e.close()
