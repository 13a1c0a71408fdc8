"""The numbers that say whether G rebuilds x and places the target in m' (issue 13)."""

from __future__ import annotations

import math

import pytest
import torch

from tfa_lightning.models.reconstruction_metrics import psnr, reconstruction_metrics, weighted_centroid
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


def test_centroid_distance_measures_where_m_prime_puts_the_target_against_a_mean_spot_baseline():
    m = torch.cat([_blob(1, 10, 10), _blob(1, 20, 20)])
    placed = torch.cat([_blob(1, 10, 13), _blob(1, 20, 17)])  # 3 px off, each where its own target is
    average = _blob(2, 15, 15)  # the same spot whatever the frame: the mean-spot baseline's answer
    near = reconstruction_metrics(m, m, m, placed)
    assert abs(float(near["m_centroid_px"]) - 3.0) < 1e-4
    assert abs(float(near["m_centroid_px_mean"]) - math.hypot(5, 5)) < 1e-4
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
