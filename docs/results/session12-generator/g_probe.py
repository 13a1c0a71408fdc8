"""Is it E or G? A fresh G trained alone on the frozen z of a trained TFA policy (issue 13).

The policy's own m' misses the target (val/m_centroid_px 14-24 px, a fixed spot 12 px) while a linear
read-out of the same z finds the teacher's mask centroid within 2.5-3.9 px (val/where_px). This fits a
new G to (mu -> x, m) on the push training frames, E frozen (eval mode, z = mu), with the cpu scale's
L_rec (||x' - x||^2 + 10 ||m' - m||^2, the m term uniform or target-weighted: lit.policy.masked_rec_loss),
no D, then measures it on the validation windows' last frames as the policy's validation step does
(models.reconstruction_metrics). If this G places m' where m has the target, z carries enough and the
joint training (L_rec's weighting, D, the budget) is what keeps the policy's G from drawing it. The
last variant feeds G a sampled z (mu + sigma * eps with E's own sigma), as the policy's training does:
if that G misses, the VAE's noise hides where the target is from G in training.

    python docs/results/session12-generator/g_probe.py CKPT DATA MASKS [--steps 2000] > g_probe.md
    python docs/results/session12-generator/g_probe.py CKPT DATA MASKS --first 3   # the last variant alone
"""

import argparse
import time

import torch
import torch.nn.functional as F

from tfa_lightning.lit.datamodule import policy_windows
from tfa_lightning.lit.policy import load_policy, masked_rec_loss
from tfa_lightning.models.generator import Generator
from tfa_lightning.models.reconstruction_metrics import psnr, reconstruction_metrics

# (G start, m term, z): z = mu as validation sees it, or sampled as training feeds G (mu + sigma * eps, E's own sigma)
VARIANTS = [("linear", "uniform", "mu"), ("linear", "target", "mu"), ("broadcast", "target", "mu"),
            ("linear", "target", "sampled")]


@torch.no_grad()
def encode(policy, loader, every: int) -> dict[str, torch.Tensor]:
    """mu, x, m and the teacher's mask of every ``every``-th frame of each window (every=0: the last)."""
    out: dict[str, list[torch.Tensor]] = {"mu": [], "logvar": [], "x": [], "m": [], "mask": []}
    for batch in loader:
        frames, t = batch["frames"], batch["frames"].shape[1]
        keep = torch.arange(t - 1, t) if every == 0 else torch.arange(0, t, every)
        x = frames[:, keep].flatten(0, 1)
        bow = policy.command_input(batch["bow"]).repeat_interleave(len(keep), 0)
        mu, logvar = policy.encoder(x, bow)
        out["mu"].append(mu)
        out["logvar"].append(torch.zeros_like(mu) if logvar is None else logvar)
        out["x"].append(x)
        out["m"].append(batch["masks"][:, keep].flatten(0, 1))
        out["mask"].append(batch["mask"][:, keep].flatten(0, 1))
    return {k: torch.cat(v) for k, v in out.items()}


def row(gen: torch.nn.Module, val: dict, start: str, weighting: str, z: str, seconds: float) -> str:
    """One table row: ``gen`` (eval mode) on the validation frames, measured as the validation step does."""
    with torch.no_grad():
        parts = [gen(val["mu"][j:j + 256]) for j in range(0, len(val["mu"]), 256)]
        x_prime, m_prime = (torch.cat(p) for p in zip(*parts))
        r = reconstruction_metrics(val["x"], x_prime, val["m"], m_prime)
        m_psnr = float(psnr(m_prime, val["m"]).mean())
    return (f"| {start} | {weighting} | {z} | {float(r['m_centroid_px']):.2f} | {float(r['m_centroid_px_mean']):.2f} | "
            f"{float(r['x_psnr']):.2f} | {float(r['x_psnr_mean_frame']):.2f} | {m_psnr:.1f} | {seconds:.0f} |")


def fit(train: dict, val: dict, start: str, weighting: str, z: str, cfg: dict, steps: int, rec_masked: float) -> str:
    torch.manual_seed(0)
    gen = Generator(cfg["image_size"], cfg["width"], cfg["z_dim"], 0, True, cfg["norm"], broadcast=start == "broadcast")
    opt = torch.optim.Adam(gen.parameters(), 1e-3)
    t0, n = time.perf_counter(), len(train["mu"])
    for _ in range(steps):
        i = torch.randint(0, n, (32,))
        mu = train["mu"][i]
        x_prime, m_prime = gen(mu + (train["logvar"][i] / 2).exp() * torch.randn_like(mu) if z == "sampled" else mu)
        m_term = masked_rec_loss(m_prime, train["m"][i], train["mask"][i] if weighting == "target" else None)
        loss = F.mse_loss(x_prime, train["x"][i]) + rec_masked * m_term
        opt.zero_grad()
        loss.backward()
        opt.step()
    return row(gen.eval(), val, start, weighting, z, time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ckpt", help="a TFA policy checkpoint (its E gives z = mu)")
    parser.add_argument("data", help="the dataset it was trained on")
    parser.add_argument("masks", help="its teacher's mask cache, DATA/masks/<key>")
    parser.add_argument("--steps", type=int, default=2000, help="G updates of 32 frames per variant")
    parser.add_argument("--every", type=int, default=2, help="training frames: every n-th step of each window")
    parser.add_argument("--first", type=int, default=0, help="start at this variant (the table's rows resume)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    policy = load_policy(args.ckpt)
    cfg = policy.cfg
    dm = policy_windows(dict(policy.hparams), args.data, args.masks)
    train, val = encode(policy, dm.train_dataloader(), args.every), encode(policy, dm.val_dataloader(), 0)
    print(f"{len(train['mu'])} training frames, {len(val['mu'])} validation frames (each window's last); "
          f"{args.steps} steps of 32; checkpoint {args.ckpt}\n")
    print("| G start | m term | G trained on z = | m' peak off (px) | fixed spot (px) | x' PSNR (dB) | mean frame (dB) "
          "| m' PSNR (dB) | s |")
    print("|---|---|---|---|---|---|---|---|---|")
    own = "broadcast" if policy.cfg["generator_broadcast"] else "linear"
    print(row(policy.generator, val, f"{own} (the policy's own G, trained jointly)", policy.cfg["masked_rec"],
              "sampled, E trained with it", 0))
    for start, weighting, z in VARIANTS[args.first:]:
        print(fit(train, val, start, weighting, z, cfg, args.steps, float(policy.weights["rec_masked"])), flush=True)


if __name__ == "__main__":
    main()
