"""The rollout runner and the parallel evaluation, in the real PyBullet world at 32 x 32."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from tfa_lightning.core.commands import commands_for_task
from tfa_lightning.core.seeds import range_of
from tfa_lightning.report.gorilla import (
    closed_loop_reconstruction,
    gorilla_figure,
    pick_steps,
    reproduced_share,
    side_by_side,
)
from tfa_lightning.rollout.evaluate import evaluate, make_jobs, resolve_commands
from tfa_lightning.rollout.policies import RandomPolicy, check_spec

torch.set_num_threads(1)
SIM = {"image_size": 32}


@pytest.mark.slow
def test_expert_succeeds_and_random_policy_does_not():
    expert = evaluate({"kind": "expert"}, "push", 1, sim=SIM)
    assert len(expert) == 4 and all(range_of(r.seed) == "test" for r in expert)
    assert sum(r.success for r in expert) >= 3, [r.record() for r in expert]
    assert all(r.failure is None for r in expert if r.success)

    push = commands_for_task("push")[:2]
    for mode in ("uniform", "walk"):
        rand = evaluate({"kind": "random", "mode": mode}, push, 1, sim=SIM, max_steps=40)
        assert not any(r.success for r in rand)
        assert all(r.failure in ("never_reached", "not_done", "not_home", "wrong_object") for r in rand)


@pytest.mark.slow
def test_two_workers_give_the_same_episodes_in_the_same_order():
    # The random walk is reseeded per episode: its actions must not depend on which worker ran it.
    args = dict(commands=commands_for_task("push")[:2], episodes_per_command=2, sim=SIM, max_steps=12, keep_frames=4)
    one = evaluate({"kind": "random", "mode": "walk"}, workers=1, **args)
    two = evaluate({"kind": "random", "mode": "walk"}, workers=2, **args)
    assert [r.record() for r in one] == [r.record() for r in two]
    assert len({r.seed for r in one}) == 4
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.frames, b.frames)
    assert not np.array_equal(one[0].actions, one[1].actions)  # different episodes, different draws


def test_jobs_and_specs():
    jobs = make_jobs(resolve_commands("push"), 3, start_seed=2, keep_frames=2, keep_reconstructions=1)
    assert len(jobs) == 12 and len({j.seed for j in jobs}) == 12 and all(range_of(j.seed) == "test" for j in jobs)
    val = make_jobs(resolve_commands("push"), 3, start_seed=2, keep_frames=0, keep_reconstructions=0, seed_range="val")
    assert all(range_of(j.seed) == "val" for j in val) and {j.seed for j in val}.isdisjoint(j.seed for j in jobs)
    with pytest.raises(ValueError, match="seed_range='train' is the demonstration range"):
        make_jobs(resolve_commands("push"), 1, start_seed=0, keep_frames=0, keep_reconstructions=0, seed_range="train")
    assert [j.record for j in jobs[:3]] == [True, True, False] and [j.reconstructions for j in jobs[:2]] == [True, False]
    assert jobs != make_jobs(resolve_commands("push"), 3, start_seed=3, keep_frames=2, keep_reconstructions=1)
    with pytest.raises(ValueError, match="kind"):
        check_spec({"kind": "oracle"})
    with pytest.raises(FileNotFoundError, match="does not exist"):
        check_spec({"kind": "checkpoint", "path": "/nonexistent/policy.ckpt"})
    with pytest.raises(ValueError, match="outside the vocabulary"):
        resolve_commands(["push the green box from left to right"])


def test_random_policy_stays_in_bounds_and_reseeds():
    low, high = -np.ones(8, np.float32), np.ones(8, np.float32)
    policy = RandomPolicy(low, high, lambda: np.zeros(8, np.float32), mode="walk", step=0.5)
    runs = []
    for _ in range(2):
        policy.reseed(7)
        policy.reset(commands_for_task("push")[0])
        runs.append(np.stack([policy.act(np.zeros((4, 4, 3), np.uint8)) for _ in range(50)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].min() >= -1 and runs[0].max() <= 1 and runs[0].std() > 0.1


def test_gorilla_figure_needs_reconstructions(tmp_path):
    (episode,) = evaluate({"kind": "random"}, commands_for_task("push")[:1], 1, sim=SIM, max_steps=10, keep_frames=1)
    with pytest.raises(ValueError, match="keep_reconstructions"):
        gorilla_figure(episode, tmp_path / "g.png")
    # The figure itself, from the episode's frames standing in for x' and m'.
    episode.reconstructions = (255 - episode.frames, episode.frames // 2)
    episode.disturbances = [{"kind": "gorilla", "step": 4}]
    path = gorilla_figure(episode, tmp_path / "g.png", n_columns=4)
    assert path.stat().st_size > 1000
    assert list(pick_steps(10, 4, 4)) == [2, 4, 7, 9] and list(pick_steps(10, 4, None)) == [0, 3, 6, 9]


def test_the_share_of_the_disturbance_x_prime_rebuilds_and_two_methods_side_by_side(tmp_path):
    frames = np.full((6, 8, 8, 3), 100, np.uint8)
    segs = np.zeros((6, 8, 8), np.uint8)
    segs[2:4, :2, :] = 255  # a hand in view at steps 2 and 3: 32 pixels
    frames[segs == 255] = 250
    keeps = frames.copy()
    keeps[2, 0] = 100  # x' leaves out one row of the hand (8 of its 32 pixels) and rebuilds the rest
    share = reproduced_share(frames, segs, keeps)
    assert share == {"disturbance": 0.75, "elsewhere": 1.0, "disturbance_pixels": 32, "frames_in_view": 2}
    ignores = np.full_like(frames, 100)  # x' of the scene without the hand
    assert reproduced_share(frames, segs, ignores)["disturbance"] == 0.0
    assert np.isnan(reproduced_share(frames, np.zeros_like(segs), ignores)["disturbance"])

    (episode,) = evaluate({"kind": "random"}, commands_for_task("push")[:1], 1, sim=SIM, max_steps=6, keep_frames=1)
    episode.frames, episode.segs, episode.disturbances = frames, segs, [{"kind": "hands", "step": 2}]
    for method, x_prime in (("tfa", ignores), ("wo_tfa", frames.copy())):
        episode.reconstructions = (x_prime, frames // 2)
        (tmp_path / method).mkdir()
        (tmp_path / method / "results.json").write_text(json.dumps({"meta": {"method": method}}))
        gorilla_figure(episode, tmp_path / method / f"gorilla_visual_{episode.seed}.png", n_columns=4)
    infos = side_by_side([tmp_path / "tfa", tmp_path / "wo_tfa"], tmp_path / "both.png")
    assert infos["tfa"]["share"]["disturbance"] == 0.0 and infos["wo_tfa"]["share"]["disturbance"] == 1.0
    assert (tmp_path / "both.png").stat().st_size > 1000
    (tmp_path / "tfa_b").mkdir()  # a second run of one method (a variant): both kept, named by folder
    for name in ("results.json", f"gorilla_visual_{episode.seed}.npz"):
        (tmp_path / "tfa_b" / name).write_bytes((tmp_path / "wo_tfa" / name).read_bytes())
    (tmp_path / "tfa_b" / "results.json").write_text(json.dumps({"meta": {"method": "tfa"}}))
    twice = side_by_side([tmp_path / "tfa", tmp_path / "tfa_b"], tmp_path / "twice.png")
    assert {k: v["share"]["disturbance"] for k, v in twice.items()} == {"tfa (tfa)": 0.0, "tfa (tfa_b)": 1.0}
    with pytest.raises(FileNotFoundError, match="holds no gorilla_.*disturbance=visual"):
        side_by_side([tmp_path], tmp_path / "none.png")


def test_m_prime_placement_on_closed_loop_frames_is_the_centroid_distance_it_says():
    """On an episode's own frames: m' drawing the target where m has it is 0 px off, the same blob 5 columns
    over is 5 px off; a fixed spot's baseline and x' PSNR (against the mean frame's) stand beside it."""
    frames = np.full((4, 16, 16, 3), 90, np.uint8)
    masked = np.full_like(frames, 128)  # 128: 0 on the [-1, 1] scale, masked out
    for t in range(4):  # the target moves one row a step
        frames[t, 2 + t:5 + t, 3:6] = 250
        masked[t, 2 + t:5 + t, 3:6] = 250
    shifted = np.roll(masked, 5, axis=2)
    on = closed_loop_reconstruction(frames, masked, frames, masked)
    off = closed_loop_reconstruction(frames, masked, np.full_like(frames, 90), shifted)
    assert on["m_centroid_px"] == pytest.approx(0.0, abs=1e-4) and off["m_centroid_px"] == pytest.approx(5.0, abs=1e-4)
    assert on["m_centroid_px_mean"] == pytest.approx(0.5, abs=1e-4)  # rows 3..6 from their mean 4.5: 1.5, 0.5 (lower median)
    assert on["x_psnr"] > 60 > off["x_psnr"] and on["frames"] == 4
    assert set(closed_loop_reconstruction(frames, None, frames, None)) == {"x_psnr", "x_psnr_mean_frame", "frames"}
    # Over several episodes the fixed spot is that of all their frames: within one it would know the scene.
    from types import SimpleNamespace

    from tfa_lightning.report.gorilla import closed_loop_summary

    still = np.full((4, 16, 16, 3), 128, np.uint8)
    still[:, 2:5, 3:6] = 250  # a target that does not move
    there = np.roll(still, 8, axis=2)  # another scene: the target 8 columns over
    episodes = [SimpleNamespace(seed=s, command="c", disturbances=[], frames=m, reconstructions=(m, m))
                for s, m in ((1, still), (2, there))]
    summary = closed_loop_summary(episodes, {1: still, 2: there})
    assert [e["m_centroid_px_mean"] for e in summary["episodes"]] == [0.0, 0.0]
    assert summary["all_frames"]["m_centroid_px_mean"] == pytest.approx(4.0, abs=1e-4)
    assert summary["all_frames"]["m_centroid_px"] == pytest.approx(0.0, abs=1e-4) and summary["all_frames"]["frames"] == 8


@pytest.mark.slow
def test_callback_logs_success_writes_media_and_checkpoint_keeps_best(tmp_path):
    import lightning.pytorch as pl
    from lightning.pytorch.callbacks import ModelCheckpoint
    from test_eval import DATA_INFO, _model, _windows
    from torch.utils.data import DataLoader

    from tfa_lightning.lit.policy import LitPolicy
    from tfa_lightning.rollout.callback import RolloutCallback

    one = [commands_for_task("push")[2].sentence]
    rollout = RolloutCallback(every_n_epochs=1, episodes_per_command=1, commands=one, sim={**SIM, "max_steps": 8},
                              workers=1, n_videos=1, out_dir=str(tmp_path / "rollouts"))
    best = ModelCheckpoint(dirpath=tmp_path / "ckpt", monitor="rollout/success", mode="max", save_top_k=1,
                           every_n_epochs=1, save_on_train_epoch_end=True)
    class Windows(pl.LightningDataModule):  # the callback draws x, x', m, m' from the val loader
        def train_dataloader(self):
            return DataLoader(_windows(2), batch_size=2)

        def val_dataloader(self):
            return DataLoader(_windows(1), batch_size=1)

    data = Windows()
    trainer = pl.Trainer(accelerator="cpu", max_epochs=1, limit_train_batches=1, logger=False,
                         callbacks=[rollout, best], enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(LitPolicy(_model("tfa"), DATA_INFO), datamodule=data)
    logged = {k: float(v) for k, v in trainer.callback_metrics.items() if k.startswith("rollout/")}
    assert logged == {"rollout/success": 0.0, "rollout/success_push": 0.0, "rollout/push_blue_box": 0.0}
    assert best.best_model_path and best.best_model_score is not None
    folder = tmp_path / "rollouts" / "epoch_000"
    assert (folder / "results.json").exists() and len(list(folder.glob("video_*.mp4"))) == 1
    assert (folder / "reconstructions.png").stat().st_size > 1000


@pytest.mark.slow
def test_best_checkpoint_keeps_the_rollout_epoch_with_more_success(tmp_path):
    """Three rollout epochs, the middle one with more success: ModelCheckpoint on rollout/success keeps it."""
    import lightning.pytorch as pl
    from lightning.pytorch.callbacks import ModelCheckpoint
    from test_eval import DATA_INFO, _model, _windows
    from torch.utils.data import DataLoader

    from tfa_lightning.lit.policy import LitPolicy
    from tfa_lightning.report.tables import load_results
    from tfa_lightning.rollout.callback import RolloutCallback

    class ExpertInEpochOne(RolloutCallback):
        """The rollouts run the scripted expert in epoch 1 and a random policy in epochs 0 and 2: success
        that surely differs between epochs (the tiny policy being trained never succeeds)."""

        def policy_spec(self, pl_module):
            return {"kind": "expert"} if pl_module.current_epoch == 1 else {"kind": "random"}

    commands = [c.sentence for c in commands_for_task("push")[:2]]
    rollout = ExpertInEpochOne(every_n_epochs=1, episodes_per_command=1, commands=commands, sim=SIM, workers=1,
                               n_videos=0, out_dir=str(tmp_path / "rollouts"))
    best = ModelCheckpoint(dirpath=tmp_path / "ckpt", filename="best-epoch{epoch:03d}", auto_insert_metric_name=False,
                           monitor="rollout/success", mode="max", save_top_k=1, every_n_epochs=1,
                           save_on_train_epoch_end=True)  # as conf/callbacks/default.yaml
    module = LitPolicy(_model("just_encoder"), DATA_INFO)
    trainer = pl.Trainer(accelerator="cpu", max_epochs=3, limit_train_batches=1, logger=False,
                         callbacks=[rollout, best], enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(module, DataLoader(_windows(2), batch_size=2))
    success = [load_results(tmp_path / "rollouts" / f"epoch_{e:03d}" / "results.json")["protocols"]["benign"]
               ["aggregate"]["overall"]["rate"] for e in range(3)]
    assert success[0] == success[2] == 0.0 and success[1] > 0, success
    ckpt = torch.load(best.best_model_path, map_location="cpu", weights_only=True)
    assert ckpt["epoch"] == 1 and best.best_model_path.endswith("best-epoch001.ckpt")
    assert float(best.best_model_score) == success[1]
    final = module.state_dict()
    assert any(not torch.equal(v, final[k]) for k, v in ckpt["state_dict"].items())  # not the last epoch's weights
