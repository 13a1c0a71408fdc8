"""The policy reads the command: FiLM conditioning of E and the val/command_gap metric.

The learning test uses windows in which only the command tells which of two squares the joint
targets follow (the push benchmark's difficulty in miniature): a policy that ignores I_c can at best
average the two, one that reads it acts for the named square, and ``val/command_gap`` (the action
error with another command's words) tells them apart.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_policy import DATA_INFO, SIZE, T, model_config, trainer
from torch.utils.data import DataLoader

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.lit.policy import LitPolicy, other_command
from tfa_lightning.models.encoder import Encoder
from tfa_lightning.models.reconstruction_metrics import weighted_centroid

PUSH = COMMANDS[6:10]
COLOURS = np.array([[0.9, -0.8, -0.8], [-0.8, 0.9, -0.8], [-0.8, -0.8, 0.9], [0.9, 0.9, -0.8]], np.float32)


def two_squares(n: int, seed: int) -> list[dict[str, torch.Tensor]]:
    """Windows with the named square and another command's square; the targets follow the named one."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        k = i % 4
        j = (k + 1 + rng.integers(3)) % 4
        frames = np.full((T, 3, SIZE, SIZE), -0.6, np.float32)
        targets = np.zeros((T, 8), np.float32)
        (y0, x0), (y1, x1) = rng.integers(1, SIZE - 9, size=(2, 2))
        for t in range(T):
            frames[t, :, y1 : y1 + 8, x1 : x1 + 8] = COLOURS[j][:, None, None]
            frames[t, :, y0 : y0 + 8, x0 : x0 + 8] = COLOURS[k][:, None, None]
            targets[t] = np.tanh(np.array([x0, y0, x0 - y0, x0 + y0, -x0, y0 / 2, x0 / 2, t]) / 8.0 - 1.0)
        c = PUSH[k]
        out.append({
            "frames": torch.from_numpy(frames), "bow": torch.from_numpy(c.bag_of_words()),
            "object": torch.tensor(c.object_id), "colour": torch.tensor(c.colour_id),
            "states": torch.from_numpy(np.roll(targets, 1, axis=0)), "targets": torch.from_numpy(targets),
        })  # fmt: skip
    return out


def test_film_starts_as_the_identity():
    """With FiLM's layers at their zero init, E(x, I_c) is the paper's encoder with the same weights."""
    torch.manual_seed(0)
    plain, film = Encoder(SIZE, 8, 16, 20, res_blocks=1), Encoder(SIZE, 8, 16, 20, res_blocks=1, film=True)
    missing, unexpected = film.load_state_dict(plain.state_dict(), strict=False)
    assert not unexpected and missing and all(k.startswith("film.") for k in missing)
    plain.eval(), film.eval()
    x, bow = torch.randn(3, 3, SIZE, SIZE), torch.rand(3, 20)
    torch.testing.assert_close(film(x, bow), plain(x, bow))
    with torch.no_grad():
        film.film[2].linear.bias[0] = 1.0  # once trained, the command scales a channel
    assert not torch.allclose(film(x, bow)[0], plain(x, bow)[0])


def test_other_command_gives_each_window_a_different_command():
    bow = torch.stack([torch.from_numpy(c.bag_of_words()) for c in (PUSH[0], PUSH[0], PUSH[1])])
    other, keep = other_command(bow)
    assert keep.all() and all(not torch.equal(o, b) for o, b in zip(other, bow))
    assert other_command(bow[:2]) is None  # one command in the batch: nothing to swap


@pytest.mark.slow
def test_a_trained_policy_acts_for_the_named_square():
    """Trained on windows where only the command tells which square to follow, the FiLM policy's actions
    depend on the command: another command's words more than double its validation action error."""
    torch.manual_seed(0)
    module = LitPolicy(model_config("just_encoder", command_film=True, z_dropout=0.0), DATA_INFO)
    train = DataLoader(two_squares(192, 0), batch_size=16, shuffle=True, generator=torch.Generator().manual_seed(0))
    val = DataLoader(two_squares(64, 1), batch_size=32)
    tr = trainer(max_epochs=50)
    tr.fit(module, train, val)
    metrics = tr.callback_metrics
    mse, gap = float(metrics["val/action_mse"]), float(metrics["val/command_gap"])
    assert gap > mse, f"the command barely matters: action error {mse:.4f}, with another command +{gap:.4f}"


def test_the_command_gap_report_on_real_windows(push_dataset, tmp_path, capsys):
    """report.command_gap on a real dataset's validation windows: a blind policy's gap is exactly zero,
    the same weights reading the command have one; a missing file or a name too many is a clear error."""
    from tfa_lightning.report import command_gap as report

    torch.manual_seed(0)
    module = LitPolicy(model_config("tfa", command_film=True), DATA_INFO)
    with torch.no_grad():  # a FiLM layer that has learnt something
        module.encoder.film[1].linear.weight.normal_(0, 0.5)
    blind = LitPolicy(model_config("tfa_blind", command_film=True), DATA_INFO)
    blind.load_state_dict(module.state_dict())  # the same weights, the command replaced by a constant
    paths = {"tfa": tmp_path / "tfa.ckpt", "tfa_blind": tmp_path / "tfa_blind.ckpt"}
    for name, m in (("tfa", module), ("tfa_blind", blind)):
        torch.save({"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams)}, paths[name])
    blind, reading = (report.command_gap(paths[n], push_dataset, window=4) for n in ("tfa_blind", "tfa"))
    assert blind["windows"] == reading["windows"] > 0
    assert blind["gap"] == 0.0 and blind["true"] > 0
    assert reading["gap"] != 0.0 and reading["gap"] == pytest.approx(reading["other"] - reading["true"])
    first = report.command_gap(paths["tfa"], push_dataset, window=4, first=True)
    assert 0 < first["windows"] < reading["windows"]  # one window per validation episode
    report.main([str(push_dataset), str(paths["tfa"]), "--names", "reading", "--window", "4"])
    assert "| reading | " in capsys.readouterr().out
    with pytest.raises(SystemExit):
        report.main([str(push_dataset), str(paths["tfa"]), "--names", "a", "b"])
    assert "--names gives 2 names for 1 checkpoints" in capsys.readouterr().err
    with pytest.raises(FileNotFoundError, match="CKPT=.*nope.ckpt does not exist"):
        report.command_gap(tmp_path / "nope.ckpt", push_dataset)


# ---- locating the named object on new scenes (L_where, E's keypoints, shifted labels) ----

LOCATE_SIZE = 64  # the cpu scale's frames: two 4 px squares, as small as the push objects


def locate_scenes(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """n first frames with two 4 px squares of different colours; the command names one. Returns the
    frames [n, 3, S, S], the commands' words, the named square's mask [n, S, S] and its centre in [-1, 1]."""
    rng = np.random.default_rng(seed)
    s = LOCATE_SIZE
    frames = np.full((n, 3, s, s), -0.6, np.float32)
    mask = np.zeros((n, s, s), np.float32)
    for i in range(n):
        k = i % 4
        j = (k + 1 + rng.integers(3)) % 4
        (y0, x0), (y1, x1) = rng.integers(2, s - 6, size=(2, 2))
        frames[i, :, y1 : y1 + 4, x1 : x1 + 4] = COLOURS[j][:, None, None]
        frames[i, :, y0 : y0 + 4, x0 : x0 + 4] = COLOURS[k][:, None, None]
        mask[i, y0 : y0 + 4, x0 : x0 + 4] = 1.0
    bow = np.stack([PUSH[i % 4].bag_of_words() for i in range(n)])
    mask_t = torch.from_numpy(mask)
    return torch.from_numpy(frames), torch.from_numpy(bow), mask_t, weighted_centroid(mask_t) / (s - 1) * 2 - 1


def locate(n_train: int, film: bool, keypoints: bool, shift: int, steps: int = 800) -> tuple[float, float]:
    """Train E (cpu sizes) and a linear read-out with L_where on n_train scenes, each batch shifted by up
    to ``shift`` px with its mask (as LitPolicy._where does); the median error (px) on the train scenes
    and on 400 new ones."""
    from tfa_lightning.lit.policy import where_loss
    from tfa_lightning.models.augment import random_shift

    torch.manual_seed(0)
    train, new = locate_scenes(n_train, 0), locate_scenes(400, 1)
    enc = Encoder(LOCATE_SIZE, 16, 32, train[1].shape[1], stochastic=False, res_blocks=0, film=film,
                  keypoints=keypoints)  # fmt: skip
    head = torch.nn.Linear(32, 2)
    opt = torch.optim.Adam([*enc.parameters(), *head.parameters()], 1e-3)
    for _ in range(steps):
        i = torch.randint(0, n_train, (32,))
        x, mask = (v.squeeze(1) for v in random_shift([train[0][i, None], train[2][i, None]], shift))
        loss = where_loss(head(enc(x, train[1][i])[0]), mask)
        opt.zero_grad()
        loss.backward()
        opt.step()
    enc.eval()
    with torch.no_grad():
        px = [float(((head(enc(x, bow)[0]) - c) * (LOCATE_SIZE - 1) / 2).norm(dim=1).median())
              for x, bow, _, c in (train, new)]  # fmt: skip
    return px[0], px[1]


def test_spatial_softmax_reads_where_each_map_peaks():
    from tfa_lightning.models.encoder import SpatialSoftmax

    h = torch.full((2, 3, 8, 8), -20.0)
    h[0, 0, 0, 7] = h[0, 1, 7, 0] = h[1, 0, 3, 3] = 20.0  # (row, column)
    h[0, 2, 0, 0] = h[0, 2, 7, 7] = 20.0  # two equal peaks: their midpoint
    points = SpatialSoftmax()(h).detach()  # [x of each channel, then y of each channel]
    torch.testing.assert_close(points[0], torch.tensor([1.0, -1.0, 0.0, -1.0, 1.0, 0.0]))
    assert points[1, 0] == pytest.approx((3 / 7) * 2 - 1) and points[1, 3] == pytest.approx((3 / 7) * 2 - 1)
    enc = Encoder(SIZE, 8, 16, 20, res_blocks=1, keypoints=True)
    mu, logvar = enc(torch.randn(2, 3, SIZE, SIZE), torch.rand(2, 20))
    assert mu.shape == logvar.shape == (2, 16) and enc.mu.in_features == 8 * 8 * 2 * 2 + 2 * 4 * 8


def test_l_where_on_shifted_frames_moves_the_label_with_the_frame():
    """where_shift: in training, L_where reads E on shifted copies of the visual frames against the centroid
    of their masks shifted the same way; in evaluation (and with where_shift=0) on the frames as they are."""
    from test_policy import windows

    from tfa_lightning.lit.policy import where_loss
    from tfa_lightning.models.augment import random_shift

    ws = [w | {"mask": (w["masks"] > -1).all(1).float()} for w in windows(4)]
    batch = next(iter(DataLoader(ws, batch_size=4)))
    weights = {**model_config("tfa")["loss_weights"], "where": 2.0}
    module = LitPolicy(model_config("tfa", where_shift=3, loss_weights=weights), DATA_INFO).train()
    with torch.no_grad():
        torch.manual_seed(5)
        inp = module.inputs(batch)
        fwd = module.visual_forward(inp)
        state = torch.get_rng_state()
        got = module._where(inp, fwd)
        torch.set_rng_state(state)
        vis = inp["vis"]
        x, mask = (v.squeeze(1) for v in random_shift([vis["x"][:, None], vis["mask"][:, None]], 3))
        assert not torch.equal(mask, vis["mask"])  # the masks moved
        torch.testing.assert_close(got, where_loss(module.where(module.encoder(x, vis["bow"])[0]), mask))
        module.eval()
        inp = module.inputs(batch)
        fwd = module.visual_forward(inp)
        torch.testing.assert_close(module._where(inp, fwd), where_loss(module.where(fwd["z"]), inp["mask"]))


@pytest.mark.slow
def test_shifted_labels_let_e_locate_the_named_square_in_new_scenes():
    """With 200 scenes, E (FiLM and keypoints) fits where the named square is in the train scenes but not in
    new ones; shifting each frame with its mask (where_shift) makes it find the square in new scenes."""
    _, plain = locate(200, film=True, keypoints=True, shift=0)
    train, shifted = locate(200, film=True, keypoints=True, shift=8)
    assert shifted < 3.0 and shifted < 0.4 * plain, f"new scenes: {shifted:.2f} px shifted, {plain:.2f} px not"
    assert train < 3.0
