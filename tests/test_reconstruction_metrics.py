"""The numbers that say whether G rebuilds x and places the target in m' (issue 13)."""

from __future__ import annotations

import math

import pytest
import torch

from tfa_lightning.lit.policy import masked_rec_loss
from tfa_lightning.models.generator import Generator
from tfa_lightning.models.reconstruction_metrics import psnr, reconstruction_metrics, weighted_centroid, where_metrics
from tfa_lightning.report.reconstruction import markdown, run_metrics


def _blob(n: int, row: int, col: int, size: int = 32) -> torch.Tensor:
    """Masked frames [n, 3, size, size]: 0 (masked out) except a 3 x 3 object of value -0.8 at (row, col)."""
    m = torch.zeros(n, 3, size, size)
    m[:, :, row - 1:row + 2, col - 1:col + 2] = -0.8
    return m


def test_psnr_is_the_textbook_figure_on_the_minus_one_to_one_scale():
    x = torch.rand(2, 3, 8, 8) * 2 - 1
    assert torch.allclose(psnr(x + 0.1, x), torch.full((2,), 10 * math.log10(4 / 0.01)), atol=1e-3)
    assert (psnr(x, x) > 90).all()  # identical: capped, not infinite


def test_centroid_is_the_weighted_mean_pixel_and_the_centre_for_an_empty_map():
    w = torch.zeros(2, 9, 11)
    w[0, 3, 5] = 2.0
    w[0, 5, 5] = 2.0
    assert torch.equal(weighted_centroid(w), torch.tensor([[4.0, 5.0], [4.0, 5.0]]))


def test_where_metric_is_the_read_outs_distance_in_pixels_to_the_mask_centroid():
    """E's side of m' (issue 13): the L_where read-out, on L_where's [-1, 1] scale, against the mask centroid."""
    mask = torch.zeros(2, 33, 33)
    mask[0, 8, 8] = mask[1, 24, 24] = 1.0
    exact = torch.tensor([[-0.5, -0.5], [0.5, 0.5]])  # (8, 8) and (24, 24) on a 33-pixel frame
    got = where_metrics(exact, mask)
    assert float(got["where_px"]) == pytest.approx(0.0, abs=1e-5)
    assert float(got["where_px_mean"]) == pytest.approx(math.hypot(8, 8))  # both 8 px each way from the mean spot
    off = where_metrics(exact + torch.tensor([[0.25, 0.0], [0.0, -0.25]]), mask)  # 4 px off each
    assert float(off["where_px"]) == pytest.approx(4.0)
    fixed = where_metrics(torch.zeros(2, 2), mask)  # always the centre: the mean spot's answer
    assert float(fixed["where_px"]) == pytest.approx(float(fixed["where_px_mean"]))


def test_centroid_distance_measures_where_m_prime_puts_the_target_against_a_mean_spot_baseline():
    m = torch.cat([_blob(1, 10, 10), _blob(1, 20, 20)])
    placed = torch.cat([_blob(1, 10, 13), _blob(1, 20, 17)])  # 3 px off, each where its own target is
    average = _blob(2, 15, 15)  # the same spot whatever the frame: the mean-spot baseline's answer
    near = reconstruction_metrics(m, m, m, placed)
    assert abs(float(near["m_centroid_px"]) - 3.0) < 1e-4
    assert abs(float(near["m_centroid_px_mean"]) - math.hypot(5, 5)) < 1e-4
    hazy = reconstruction_metrics(m, m, m, placed + 0.05)  # a faint haze over the whole frame: still 3 px
    assert abs(float(hazy["m_centroid_px"]) - 3.0) < 1e-4
    far = reconstruction_metrics(m, m, m, average)
    assert abs(float(far["m_centroid_px"]) - float(far["m_centroid_px_mean"])) < 1e-4
    x = torch.rand(4, 3, 16, 16) * 2 - 1
    rec = reconstruction_metrics(x, x.mean(0, keepdim=True).expand_as(x))  # G paints the mean frame
    assert set(rec) == {"x_psnr", "x_psnr_mean_frame"}
    assert abs(float(rec["x_psnr"]) - float(rec["x_psnr_mean_frame"])) < 1e-4


def test_the_report_reads_the_runs_figures_and_says_what_a_wrong_folder_is(tmp_path):
    (tmp_path / "run" / "csv").mkdir(parents=True)
    (tmp_path / "run" / "csv" / "metrics.csv").write_text(
        "epoch,step,train/loss_g,val/x_psnr,val/x_psnr_mean_frame,val/m_centroid_px,val/m_centroid_px_mean\n"
        "0,9,1.5,,,,\n0,9,,14.5,13.0,6.0,7.5\n1,19,,16.0,13.0,2.5,7.5\n")
    rows = run_metrics(tmp_path / "run")
    assert [r["epoch"] for r in rows] == [0, 1] and rows[1]["val/m_centroid_px"] == 2.5
    assert "| run | 1 | 16.00 | 13.00 | 2.50 | 7.50 |" in markdown([tmp_path / "run"])
    with pytest.raises(FileNotFoundError, match=r"nowhere/csv/metrics.csv does not exist: pass the folder of a "):
        run_metrics(tmp_path / "nowhere")
    (tmp_path / "run" / "csv" / "metrics.csv").write_text("epoch,step,val/action_mse\n0,9,0.1\n")
    with pytest.raises(ValueError, match="logs none of val/x_psnr.*model=just_encoder"):
        run_metrics(tmp_path / "run")


def _train_generator(masked_rec: str, steps: int = 150, broadcast: bool = False) -> tuple[float, float]:
    """G learns m' from a z that holds a small target's position (the ideal E); returns the median m'
    centroid distance and its fixed-spot baseline on new positions."""
    torch.manual_seed(0)
    size = 32
    gen = Generator(size, 8, 4, masked=True, broadcast=broadcast)
    opt = torch.optim.Adam(gen.parameters(), lr=3e-3)

    def draw(n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        pos = torch.randint(3, size - 3, (n, 2))
        mask = torch.zeros(n, size, size)
        for i, (r, c) in enumerate(pos.tolist()):
            mask[i, r - 1:r + 2, c - 1:c + 2] = 1.0  # 9 of 1024 pixels: ~0.9% of the frame, as a target
        m = mask[:, None] * torch.tensor([0.9, -0.8, -0.8])[None, :, None, None]  # a red object, masked frame
        z = torch.cat([pos.float() / size * 2 - 1, torch.zeros(n, 2)], 1)
        return z, m, mask

    for _ in range(steps):
        z, m, mask = draw(32)
        _, m_prime = gen(z)
        loss = masked_rec_loss(m_prime, m, mask if masked_rec == "target" else None)
        opt.zero_grad()
        loss.backward()
        opt.step()
    gen.eval()
    z, m, _ = draw(64)
    with torch.no_grad():
        _, m_prime = gen(z)
    out = reconstruction_metrics(m, m, m, m_prime)
    return float(out["m_centroid_px"]), float(out["m_centroid_px_mean"])


def test_target_weighted_masked_loss_makes_g_place_a_small_target_that_the_uniform_loss_leaves_out():
    """issue 13: with ||m' - m||^2 uniform a target on 1% of the frame is 1% of the loss, and G paints it
    faintly if at all (the peak of m' 7.1 px off, a fixed spot 9.8); masked_rec=target makes G draw it in
    place (0.6 px)."""
    uniform, baseline = _train_generator("uniform")
    target, _ = _train_generator("target")
    assert uniform > 0.5 * baseline, (uniform, baseline)
    assert target < 0.2 * baseline and target < 0.25 * uniform, (target, uniform, baseline)
    m = torch.zeros(2, 3, 8, 8)
    mask = torch.zeros(2, 8, 8)
    mask[:, 2, 2] = 1.0
    m[:, :, 2, 2] = 1.0
    # the weights average 1: an m' that misses the target by a unit everywhere costs 1 either way
    assert abs(float(masked_rec_loss(m + 1, m, mask)) - 1.0) < 1e-6
    # an empty m' costs the target's share uniformly, half the loss when the target is weighted
    assert float(masked_rec_loss(torch.zeros_like(m), m, None)) == pytest.approx(1 / 64)
    assert float(masked_rec_loss(torch.zeros_like(m), m, mask)) == pytest.approx(0.5 / 64 + 0.5)


def test_the_broadcast_generator_draws_both_images_and_places_the_target():
    """generator_broadcast: z tiled with coordinates at image/8 gives x' and m' of the frame's size, and
    from a z that holds the target's position it places the target as the linear start does."""
    gen = Generator(32, 8, 4, vocab_size=3, masked=True, broadcast=True)
    x_prime, m_prime = gen(torch.randn(2, 4), torch.ones(2, 3))
    assert x_prime.shape == m_prime.shape == (2, 3, 32, 32)
    assert not hasattr(gen, "project") and gen.start[0][0].in_channels == 4 + 2  # z and (row, column)
    placed, baseline = _train_generator("target", broadcast=True)
    assert placed < 0.2 * baseline, (placed, baseline)


def test_the_report_says_what_is_missing_for_a_checkpoint(tmp_path, capsys):
    from tfa_lightning.report.reconstruction import main

    for argv, says in (([], "give run folders, or --ckpt"), (["--ckpt", "a.ckpt"], "--ckpt needs --data DATA"),
                       ([str(tmp_path), "--ckpt", "a.ckpt"], "not both")):
        with pytest.raises(SystemExit):
            main(argv)
        assert says in capsys.readouterr().err
    with pytest.raises(FileNotFoundError, match="--ckpt"):
        main(["--ckpt", str(tmp_path / "none.ckpt"), "--data", str(tmp_path)])
