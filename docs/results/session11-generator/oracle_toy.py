"""Can G draw the named object where z says it is? An oracle z (the named 4 px square's centre and its
command's words, zeros elsewhere) on the two-squares toy of tests/test_command_following.py (64 x 64,
the cpu scale's G: width 16, z 32), trained on 200 scenes with L_rec = ||x' - x||^2 + 10 ||m' - m||^2
(the cpu scale's weights), 600 steps of 32. Prints, on 400 new scenes, the median distance between the
peaks of m' and m (models/reconstruction_metrics.py, what the policy logs as val/m_centroid_px), the
same for a fixed spot (the mean target centre), and x' and m' PSNR, per G start and m-term weighting.

    python docs/results/session11-generator/oracle_toy.py > docs/results/session11-generator/oracle_toy.md
"""

import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests"))
from test_command_following import locate_scenes  # noqa: E402

from tfa_lightning.lit.policy import masked_rec_loss  # noqa: E402
from tfa_lightning.models.generator import Generator  # noqa: E402
from tfa_lightning.models.reconstruction_metrics import psnr, reconstruction_metrics  # noqa: E402

torch.set_num_threads(1)
VARIANTS = [("linear", "uniform"), ("linear", "target"), ("broadcast", "uniform"), ("broadcast", "target")]


def oracle_z(centre: torch.Tensor, bow: torch.Tensor) -> torch.Tensor:
    z = torch.zeros(len(centre), 32)
    z[:, :2], z[:, 2 : 2 + bow.shape[1]] = centre, bow
    return z


def run(start: str, weighting: str, n_train: int = 200, steps: int = 600) -> str:
    torch.manual_seed(0)
    train, new = locate_scenes(n_train, 0), locate_scenes(400, 1)
    gen = Generator(64, 16, 32, 0, masked=True, broadcast=start == "broadcast")
    opt = torch.optim.Adam(gen.parameters(), 1e-3)
    t0 = time.perf_counter()
    for _ in range(steps):
        i = torch.randint(0, n_train, (32,))
        x, bow, mask, centre = (v[i] for v in train)
        x_prime, m_prime = gen(oracle_z(centre, bow))
        m = x * mask[:, None]
        loss = F.mse_loss(x_prime, x) + 10 * masked_rec_loss(m_prime, m, mask if weighting == "target" else None)
        opt.zero_grad()
        loss.backward()
        opt.step()
    gen.eval()
    with torch.no_grad():
        x, bow, mask, centre = new
        x_prime, m_prime = gen(oracle_z(centre, bow))
        m = x * mask[:, None]
        r = reconstruction_metrics(x, x_prime, m, m_prime)
        m_psnr = float(psnr(m_prime, m).mean())
    return (f"| {start} | {weighting} | {float(r['m_centroid_px']):.2f} | {float(r['m_centroid_px_mean']):.2f} | "
            f"{float(r['x_psnr']):.1f} | {m_psnr:.1f} | {time.perf_counter() - t0:.0f} |")


if __name__ == "__main__":
    print("| G start | m term | m' peak off (px) | fixed spot (px) | x' PSNR (dB) | m' PSNR (dB) | s |")
    print("|---|---|---|---|---|---|---|")
    for start, weighting in VARIANTS:
        print(run(start, weighting), flush=True)
