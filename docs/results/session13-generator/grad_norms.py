"""Which loss term moves G? Gradient norms of each term of L_G on G's and E's weights (issue 13).

A G fitted alone on a trained policy's frozen z places m' within 2.1-2.5 px of the target
(session12-generator/g_probe.py); the jointly trained G stays at 9-24 px. Jointly, G's step is
one Adam step on the weighted sum L_G, its gradient clipped per part (``optim.grad_clip``). This
takes training batches of the push windows with the checkpoint in training mode (z sampled, as the
G step sees it) and prints, per term as it enters L_G (its weight applied), the norm of its
gradient on G's weights and on E's, the median over ``--batches`` batches. A term whose G norm is
far above L_rec's m part steers G, and after clipping the m part's share of the step shrinks
with it.

    python docs/results/session13-generator/grad_norms.py CKPT DATA MASKS [--batches 8] > grad_norms.md
"""

import argparse
import itertools

import torch
import torch.nn.functional as F

from tfa_lightning.lit.datamodule import policy_windows
from tfa_lightning.lit.policy import _class_loss, load_policy, masked_rec_loss


def terms(policy, inp: dict, fwd: dict) -> dict[str, torch.Tensor]:
    """L_G's terms, each with its weight, as LitPolicy.generator_losses adds them (split per D head)."""
    w, vis, d = policy.weights, inp["vis"], policy.discriminator
    b, t = inp["B"], inp["T"]
    params, _ = policy.motor(fwd["z"].view(b, t, -1), joint_state=inp["states"])
    out = {"motor": w["motor"] * params.nll(inp["targets"]).mean(),
           "rec x": w["rec"] * F.mse_loss(fwd["x_prime"], vis["x"])}
    weigh = vis["mask"] if policy.cfg["masked_rec"] == "target" else None
    if policy.cfg["use_masks"]:
        out["rec m"] = w["rec"] * w["rec_masked"] * masked_rec_loss(fwd["m_prime"], vis["m"], weigh)
    if policy.where is not None:
        out["where"] = w["where"] * policy._where(inp, fwd)  # on shifted copies (where_shift), as trained
    if fwd["logvar"] is not None:
        mu, logvar = fwd["mu"], fwd["logvar"]
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
        out["prior"] = w["prior"] * (kl / inp["x"][0].numel() if policy.cfg["kl_per_pixel"] else kl)
    if d is not None:
        d.requires_grad_(False)
        out["gd x"] = w["gd"] * _class_loss(d(fwd["x_prime"], "full"), vis["object"], vis["colour"])
        if policy.cfg["use_masks"]:
            judged = fwd["m_judged"] if fwd.get("m_judged") is not None else fwd["m_prime"]  # masked_gd=encoder
            out["gd m"] = w["gd"] * _class_loss(d(judged, "masked"), vis["object"], vis["colour"])
    return out


def norm(loss: torch.Tensor, params: list[torch.Tensor]) -> float:
    grads = torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
    return float(torch.sqrt(sum(((g * g).sum() for g in grads if g is not None), torch.tensor(0.0))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ckpt", help="a policy checkpoint")
    parser.add_argument("data", help="the dataset it was trained on")
    parser.add_argument("masks", help="its teacher's mask cache, DATA/masks/<key>")
    parser.add_argument("--batches", type=int, default=8, help="training batches (16 windows each)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy = load_policy(args.ckpt).train()
    dm = policy_windows(dict(policy.hparams), args.data, args.masks)
    g_params, e_params = list(policy.generator.parameters()), list(policy.encoder.parameters())
    rows: dict[str, list[tuple[float, float, float]]] = {}
    for batch in itertools.islice(dm.train_dataloader(), args.batches):
        inp = policy.inputs(batch)
        fwd = policy.visual_forward(inp)
        for name, loss in terms(policy, inp, fwd).items():
            rows.setdefault(name, []).append((float(loss), norm(loss, g_params), norm(loss, e_params)))
    print(f"checkpoint {args.ckpt}; {args.batches} training batches of 16 windows, training mode; "
          f"grad_clip {policy.cfg['optim']['grad_clip']} per part; medians\n")
    print("| term (weighted) | loss | grad norm on G | grad norm on E |")
    print("|---|---|---|---|")
    for name, r in rows.items():
        loss, g, e = (sorted(v[i] for v in r)[len(r) // 2] for i in range(3))
        print(f"| {name} | {loss:.3f} | {g:.3g} | {e:.3g} |")


if __name__ == "__main__":
    main()
