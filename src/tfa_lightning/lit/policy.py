"""LitPolicy: the VAE-GAN visual network + motor network trained end to end (paper Secs. 3.2-3.3).

One module for the four policies of Table 1; config switches turn parts off
(never copies): ``use_generator`` (off = Just Encoder), ``use_discriminator``
(off = Traditional VAE), ``use_masks`` (off = w/o TFA), ``use_prior``; and
``blind`` (issue 9's learned floor: E and G get a constant instead of the command).

Manual optimisation, per batch of windows (x: frames, m: the teacher's masked
frames, (x', m') = G(z), z ~ E(x, I_c); the paper's X = (x, m), X' = (x', m')):

1. E and G run once (z by reparameterisation; the graph is kept for step 3).
2. D step: L_D = L_real + L_fake + L_noise (eqs. 7-9) on D's full head (x, x')
   and, with masks, its masked head (m, m'); fakes are detached, so only D gets gradients.
3. E + G + motor step: L_G = L_GD + L_rec + L_prior + L_motor (+ L_fea) (eqs. 10-14),
   D frozen (no weight gradients) but differentiable w.r.t. its input.

Each equation is computed in one place, marked with its number in the paper. Reusing
step 1's forward for step 3 is exact: the D step changes only D's weights.
``trainer.global_step`` counts two optimizer steps per batch here, so ``batches_seen``
(saved in checkpoints) counts batches for budgets.

The rollout side (``tfa_lightning.rollout.agent.PolicyAgent``) puts a trained module
behind ``reset(command)`` / ``act(frame)``.
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import torch
import torch.nn.functional as F
from omegaconf import DictConfig, OmegaConf

from tfa_lightning.core.checkpoints import read_checkpoint
from tfa_lightning.models.augment import random_shift
from tfa_lightning.models.discriminator import Discriminator, DiscriminatorOutput
from tfa_lightning.models.encoder import Encoder, reparameterize
from tfa_lightning.models.generator import Generator
from tfa_lightning.models.mdn import check_action
from tfa_lightning.models.motor import MotorNetwork
from tfa_lightning.models.reconstruction_metrics import reconstruction_metrics, unit_centroid, where_metrics

MODEL_KEYS = (
    "name", "use_generator", "use_discriminator", "use_masks", "use_prior", "use_state", "image_size", "width",
    "z_dim", "lstm_hidden", "mdn_components", "norm", "generator_command", "z_dropout", "mdn_sigma_min",
    "loss_weights", "kl_per_pixel", "optim", "epochs", "action", "res_blocks", "visual_frames", "blind",
    "command_film", "masked_rec", "augment_shift", "encoder_keypoints", "where_shift", "generator_broadcast",
    "masked_detach", "masked_gd",
)  # fmt: skip
LOSS_WEIGHTS = ("real", "fake", "noise", "gd", "rec", "rec_masked", "prior", "motor", "fea", "where")
MASKED_REC = ("uniform", "target")  # how ||m' - m||^2 weights its pixels (masked_rec_loss)
MASKED_GD = ("both", "encoder")  # what D's masked head in L_GD trains: E and G (the paper) | E alone, through a held G
DATA_INFO_KEYS = ("vocab_size", "n_objects", "n_colours", "image_size", "joint_stats")


def _plain(cfg: Mapping[str, Any], what: str) -> dict[str, Any]:
    """A plain dict (resolved) so save_hyperparameters stores no DictConfig and checkpoints load weights_only."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    if not isinstance(cfg, Mapping):
        raise TypeError(f"LitPolicy {what} must be a mapping (conf/model/*.yaml, dm.data_info), got {type(cfg)}")
    return copy.deepcopy(dict(cfg))


def trained_action(model: Mapping[str, Any]) -> str:
    """The model's run-time action rule (``models.mdn.ACTIONS``); checkpoints from before the key
    have ``sample_actions``: true, a draw, or false, the most probable component's mean."""
    return model.get("action") or ("sample" if model.get("sample_actions") else "mode")


def _check(model: dict[str, Any], data_info: dict[str, Any]) -> None:
    missing = [k for k in MODEL_KEYS if k not in model]
    if missing:
        raise ValueError(f"model config lacks {missing}: compose it from conf/model/_policy_base.yaml")
    missing = [k for k in LOSS_WEIGHTS if k not in model["loss_weights"]]
    if missing:
        raise ValueError(f"model.loss_weights lacks {missing} (conf/model/_policy_base.yaml lists them all)")
    missing = [k for k in DATA_INFO_KEYS if k not in data_info]
    if missing:
        raise ValueError(f"data_info lacks {missing}: pass EpisodeDataModule.data_info after setup()")
    name = model["name"]
    if (model["use_discriminator"] or model["use_masks"]) and not model["use_generator"]:
        raise ValueError(f"model {name}: use_discriminator/use_masks need use_generator=true (D and m' judge G)")
    if model["blind"] and not str(name).endswith("_blind"):
        raise ValueError(
            f"model {name}: blind=true needs a name ending in _blind (model={name}_blind, or model.name={name}_blind), "
            "so that results tables never mix a command-blind policy with the one that reads the command"
        )
    if model["image_size"] != data_info["image_size"]:
        raise ValueError(
            f"model.image_size={model['image_size']} but the dataset's frames are {data_info['image_size']}: "
            "use the same scale for data and model (scale.image_size)"
        )
    if model["visual_frames"] is not None and int(model["visual_frames"]) < 1:
        raise ValueError(f"model.visual_frames={model['visual_frames']}: use null (all frames) or >= 1")
    if float(model["loss_weights"]["where"]) and not model["use_masks"]:
        raise ValueError(f"model {name}: loss_weights.where > 0 reads the teacher's masks: it needs use_masks=true")
    if model["masked_rec"] not in MASKED_REC:
        raise ValueError(f"model.masked_rec={model['masked_rec']!r}: use one of {MASKED_REC}")
    if model["masked_gd"] not in MASKED_GD:
        raise ValueError(f"model.masked_gd={model['masked_gd']!r}: use one of {MASKED_GD}")
    check_action(model["action"])
    if model["optim"]["scheduler"] not in ("none", "cosine"):
        raise ValueError(f"model.optim.scheduler={model['optim']['scheduler']!r}: use none or cosine")


@contextlib.contextmanager
def _frozen_running_stats(module: torch.nn.Module):
    """BatchNorm layers normalise with batch statistics as usual but leave their running stats
    alone: G's eval-mode statistics then describe G(E(x)), not a mix with G(z ~ N(0, I))."""
    norms = [m for m in module.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    saved = [m.momentum for m in norms]
    for m in norms:
        m.momentum = 0.0
    try:
        yield
    finally:
        for m, momentum in zip(norms, saved):
            m.momentum = momentum


@contextlib.contextmanager
def _held(module: torch.nn.Module):
    """``module``'s weights get no gradient while inside; gradients still flow through it to its inputs."""
    saved = [(p, p.requires_grad) for p in module.parameters()]
    module.requires_grad_(False)
    try:
        yield
    finally:
        for p, flag in saved:
            p.requires_grad_(flag)


def other_command(bow: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
    """For windows' commands ``bow`` [B, V]: another window's command for each ([B, V]) and which windows
    have one (a bool [B]: some other window of the batch has a different command); None if none has."""
    differs = (bow[:, None] != bow[None]).any(-1)  # [B, B]
    keep = differs.any(1)
    if not keep.any():
        return None
    pick = differs.float().argmax(1)  # the first window with another command
    return bow[pick], keep


def masked_rec_loss(m_prime: torch.Tensor, m: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """||m' - m||^2 per pixel: uniform (the paper; ``mask`` None) or, with the teacher's ``mask`` [N, H, W]
    (``masked_rec: target``), each pixel weighted by 1/2 + mask / (2 mean(mask)): the weights average 1,
    and the target's pixels weigh as much together as the rest of the frame. Uniformly, a target on
    ~0.4% of a 64 x 64 frame is ~0.4% of the loss, and G paints none: m' then teaches E nothing
    about where the named object is (issue 13: m' centroid 15.9 px off, a fixed spot's 11.8)."""
    err = (m_prime - m).pow(2)
    if mask is None:
        return err.mean()
    share = mask / mask.flatten(1).mean(1).clamp_min(1e-6)[:, None, None]
    return (err * (0.5 + 0.5 * share).unsqueeze(1)).mean()


def where_loss(where: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """L_where (beyond the paper): ||where - centroid(mask)||^2, the read-out ``where`` [N, 2] of z against
    the centroid of the teacher's mask [N, H, W] in (row, column) scaled to [-1, 1]. m' asks z for the
    named object too, but through G: at the cpu scale z at the first frame (arm at home) did not hold
    the target's position (a ridge probe's R^2 < 0) while the command moved mu by more than its spread."""
    return F.mse_loss(where, unit_centroid(mask))


def _class_loss(out: DiscriminatorOutput, objects: torch.Tensor, colours: torch.Tensor) -> torch.Tensor:
    """-log P_D(s | X) - log P_D(c | X), averaged over the batch."""
    return F.cross_entropy(out.object_logits, objects) + F.cross_entropy(out.colour_logits, colours)


class LitPolicy(pl.LightningModule):
    def __init__(self, model: Mapping[str, Any], data_info: Mapping[str, Any]) -> None:
        super().__init__()
        model, data_info = _plain(model, "model"), _plain(data_info, "data_info")
        model.setdefault("blind", False)  # checkpoints from before the switch read the command
        model.setdefault("command_film", False)  # and from before FiLM, by concatenation only
        model["loss_weights"].setdefault("rec_masked", 1.0)  # and from before the m term had its own weight
        model.setdefault("masked_rec", "uniform")  # and from before the m term could weight the target
        model["loss_weights"].setdefault("where", 0.0)  # and from before L_where
        model.setdefault("augment_shift", 0)  # and from before random shifts
        model.setdefault("encoder_keypoints", False)  # and from before E's spatial softmax
        model.setdefault("where_shift", 0)  # and from before L_where on shifted frames
        model.setdefault("generator_broadcast", False)  # and from before G's broadcast start
        model.setdefault("masked_detach", False)  # and from before m' could be kept out of E
        model.setdefault("masked_gd", "both")  # and from before D's masked head could skip G's weights
        model["action"] = trained_action(model)  # and from before the rule had three choices
        model.pop("sample_actions", None)
        _check(model, data_info)
        self.save_hyperparameters({"model": model, "data_info": data_info})
        self.automatic_optimization = False
        self.cfg = model
        self.weights = {k: float(v) for k, v in model["loss_weights"].items()}
        self.n_objects, self.n_colours = int(data_info["n_objects"]), int(data_info["n_colours"])
        self.image_size = int(model["image_size"])
        self.blind = bool(model["blind"])
        size, width, vocab, norm = self.image_size, model["width"], int(data_info["vocab_size"]), model["norm"]
        res = int(model["res_blocks"])
        self.encoder = Encoder(
            size, width, model["z_dim"], vocab, norm, stochastic=model["use_prior"], res_blocks=res,
            film=bool(model["command_film"]), keypoints=bool(model["encoder_keypoints"]),
        )
        self.generator = (
            Generator(size, width, model["z_dim"], vocab if model["generator_command"] else 0, model["use_masks"], norm,
                      broadcast=bool(model["generator_broadcast"]))
            if model["use_generator"]
            else None
        )
        self.discriminator = (
            Discriminator(size, width, self.n_objects, self.n_colours, model["use_masks"], norm, res_blocks=res)
            if model["use_discriminator"]
            else None
        )
        self.motor = MotorNetwork(
            model["z_dim"], model["lstm_hidden"], model["mdn_components"], out_dim=8,
            state_dim=8 if model["use_state"] else 0, z_dropout=model["z_dropout"], sigma_min=model["mdn_sigma_min"],
        )  # fmt: skip
        # Beyond the paper: L_where, z -> where the teacher's mask is (its centroid), a linear read-out
        self.where = torch.nn.Linear(model["z_dim"], 2) if self.weights["where"] else None
        stats = data_info["joint_stats"]
        self.register_buffer("joint_mean", torch.tensor(stats["mean"], dtype=torch.float32), persistent=False)
        self.register_buffer("joint_std", torch.tensor(stats["std"], dtype=torch.float32), persistent=False)
        # What the motor net predicts (data.targets): absolute joint targets (the paper; checkpoints from
        # before the key) or targets minus the measured joints, each with its own train-split statistics
        self.delta_targets = data_info.get("targets", "absolute") == "delta"
        t_stats = data_info.get("target_stats", stats)
        self.register_buffer("target_mean", torch.tensor(t_stats["mean"], dtype=torch.float32), persistent=False)
        self.register_buffer("target_std", torch.tensor(t_stats["std"], dtype=torch.float32), persistent=False)
        self.register_buffer("batches_seen", torch.zeros((), dtype=torch.long))

    # ---- pieces shared by training_step and the plain-PyTorch benchmark loop ----

    def command_input(self, bow: torch.Tensor) -> torch.Tensor:
        """I_c as E and G see it: the command's bag of words [N, V], or for a blind policy the
        empty bag of words (a constant: no command reaches the networks)."""
        return torch.zeros_like(bow) if self.blind else bow

    def inputs(self, batch: Mapping[str, torch.Tensor]) -> dict[str, Any]:
        """Flatten a batch of windows [B, T, ...] into frames [B*T, ...] with per-frame command tags.

        E and the motor see every frame; G and D (L_rec, L_D, L_GD, L_fea) see ``vis``: all frames,
        or ``visual_frames`` random frames per window, an unbiased and much cheaper estimate of
        those per-frame losses. ``bow`` is the networks' input I_c (:meth:`command_input`);
        ``object`` and ``colour``, D's classes, are always the command's.
        """
        shift = int(self.cfg["augment_shift"]) if self.training else 0
        if shift:  # the same random shift for a window's frames, masked frames and masks
            keys = [k for k in ("frames", "masks", "mask") if k in batch]
            batch = {**batch, **dict(zip(keys, random_shift([batch[k] for k in keys], shift)))}
        frames = batch["frames"]
        b, t = frames.shape[:2]
        x, bow = frames.flatten(0, 1), self.command_input(batch["bow"]).repeat_interleave(t, 0)
        vis: dict[str, Any] = {
            "x": x, "bow": bow, "object": batch["object"].repeat_interleave(t),
            "colour": batch["colour"].repeat_interleave(t), "index": None,
        }  # fmt: skip
        if self.cfg["use_masks"]:
            if "masks" not in batch:
                raise KeyError(
                    f"model {self.cfg['name']} (use_masks=true) needs batch['masks'], the teacher's masked frames: "
                    "build the DataModule with a mask cache (model.teacher.ckpt or a trained teacher)"
                )
            vis["m"] = batch["masks"].flatten(0, 1)
            if self.cfg["masked_rec"] == "target" or self.where is not None:
                if "mask" not in batch:
                    raise KeyError("model.masked_rec=target and loss_weights.where need batch['mask'], the teacher's "
                                   "mask (WindowDataset gives it)")
                vis["mask"] = batch["mask"].flatten(0, 1)
        mask = vis.get("mask")
        k = self.cfg["visual_frames"]
        if self.generator is not None and k is not None and k < t:
            picks = torch.rand(b, t, device=x.device).argsort(dim=1)[:, :k]
            index = (picks + t * torch.arange(b, device=x.device)[:, None]).flatten()
            vis = {key: v[index] for key, v in vis.items() if key != "index"} | {"index": index}
        return {
            "B": b, "T": t, "x": x, "bow": bow, "vis": vis, "targets": batch["targets"], "mask": mask,
            "states": batch["states"] if self.cfg["use_state"] else None,
        }  # fmt: skip

    def visual_forward(self, inp: dict[str, Any]) -> dict[str, torch.Tensor | None]:
        """E(x, I_c) -> z on every frame (eq. 6); G(z) -> (x', m') on the visual frames, and
        G(z ~ N(0, I)) for L_noise (no grad) when D is used."""
        mu, logvar = self.encoder(inp["x"], inp["bow"])
        z = reparameterize(mu, logvar) if logvar is not None and self.training else mu
        fwd: dict[str, torch.Tensor | None] = {"mu": mu, "logvar": logvar, "z": z}
        if self.generator is not None:
            vis = inp["vis"]
            z_vis = z if vis["index"] is None else z[vis["index"]]
            fwd["x_prime"], fwd["m_prime"] = self.generator(z_vis, vis["bow"])
            if self.cfg["masked_detach"] and fwd["m_prime"] is not None and torch.is_grad_enabled():
                # m' again from z with no path back to E: the m terms (L_rec's, D's masked head in L_GD) train G
                # to draw what z holds, and E is left to the motor, L_where and x'. The same values (BatchNorm's
                # batch statistics are the same), so only the gradients change.
                with _frozen_running_stats(self.generator):
                    fwd["m_prime"] = self.generator(z_vis.detach(), vis["bow"])[1]
            if self.cfg["masked_gd"] == "encoder" and self.discriminator is not None and fwd["m_prime"] is not None \
                    and torch.is_grad_enabled():
                # m' again from z through G with its weights held, for D's masked head in L_GD only: that head
                # still asks z for the named object (its gradient reaches E), but no longer steers G, whose m'
                # then learns from L_rec's m term alone (at gd 0.1 the head's gradient on G was 48x the m term's)
                with _frozen_running_stats(self.generator), _held(self.generator):
                    fwd["m_judged"] = self.generator(z_vis, vis["bow"])[1]
            if self.discriminator is not None:
                with torch.no_grad(), _frozen_running_stats(self.generator):
                    fwd["x_noise"], fwd["m_noise"] = self.generator(torch.randn_like(z_vis), vis["bow"])
        return fwd

    def _heads(self, inp: dict[str, Any], fwd: dict[str, Any], *keys: str) -> list[tuple]:
        """D's heads with what each judges: ("full", x, fwd["x_<key>"]...) and, with the masked
        branch, ("masked", m, fwd["m_<key>"]...): the paper's X = (x, m) and X' = (x', m')."""
        vis = inp["vis"]
        heads = [("full", vis["x"], *(fwd[f"x_{k}"] for k in keys))]
        if self.cfg["use_masks"]:
            heads.append(("masked", vis["m"], *(fwd[f"m_{k}"] for k in keys)))
        return heads

    def discriminator_losses(self, inp: dict[str, Any], fwd: dict[str, Any]) -> dict[str, torch.Tensor]:
        """L_real, L_fake, L_noise (eqs. 7-9), each summed over D's heads; ``d`` = L_D, their weighted sum."""
        d, vis = self.discriminator, inp["vis"]
        obj, col = vis["object"], vis["colour"]
        fake_obj, fake_col = torch.full_like(obj, self.n_objects), torch.full_like(col, self.n_colours)
        losses = {"real": 0.0, "fake": 0.0, "noise": 0.0}
        for kind, real, prime, noise in self._heads(inp, fwd, "prime", "noise"):
            # eq. 7, L_real: D names the command's object s and colour c in the real X
            losses["real"] = losses["real"] + _class_loss(d(real, kind), obj, col)
            # eq. 8, L_fake: X' = G(z ~ E(x, I_c)) is the fake class |s|+1, |c|+1
            losses["fake"] = losses["fake"] + _class_loss(d(prime.detach(), kind), fake_obj, fake_col)
            # eq. 9, L_noise: G(z ~ N(0, I)) is the fake class too
            losses["noise"] = losses["noise"] + _class_loss(d(noise, kind), fake_obj, fake_col)
        losses["d"] = sum(self.weights[k] * losses[k] for k in ("real", "fake", "noise"))
        return losses

    def generator_losses(self, inp: dict[str, Any], fwd: dict[str, Any]) -> dict[str, torch.Tensor]:
        """L_motor, and as switched on: L_prior, L_rec, L_GD, L_fea; ``g`` = L_G, their weighted sum."""
        b, t = inp["B"], inp["T"]
        params, _ = self.motor(fwd["z"].view(b, t, -1), joint_state=inp["states"])
        # eq. 14, L_motor: -log sum_i alpha_i N(J; mu_i, sigma_i) of the expert's joint targets J
        losses = {"motor": params.nll(inp["targets"]).mean()}
        if self.where is not None:
            losses["where"] = self._where(inp, fwd)
        if fwd["logvar"] is not None:
            # eq. 12, L_prior: KL(E(x, I_c) || N(0, I)) in closed form (per pixel with kl_per_pixel)
            mu, logvar = fwd["mu"], fwd["logvar"]
            kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
            losses["prior"] = kl / inp["x"][0].numel() if self.cfg["kl_per_pixel"] else kl
        if self.generator is not None:
            # eq. 13, L_rec: ||x' - x||^2 + ||m' - m||^2 (per pixel; the m term with the masked branch, weighted
            # by rec_masked inside L_rec: the target covers ~0.4% of a 64 x 64 frame, so at weight 1 an empty m'
            # costs almost nothing and G learnt to draw none)
            weigh = inp["vis"]["mask"] if self.cfg["masked_rec"] == "target" else None
            losses["rec"] = sum(
                self.weights["rec_masked"] * masked_rec_loss(prime, real, weigh)
                if kind == "masked" else F.mse_loss(prime, real)
                for kind, real, prime in self._heads(inp, fwd, "prime")
            )
        if self.discriminator is not None:
            losses.update(self._adversarial(inp, fwd))
        losses["g"] = sum(self.weights[k] * v for k, v in losses.items())  # rec_masked is inside L_rec
        return losses

    def _where(self, inp: dict[str, Any], fwd: dict[str, Any]) -> torch.Tensor:
        """L_where on z of every frame, or with ``where_shift`` (training only) on E's mu of a copy of the
        visual frames, each shifted at random with its mask, so the label moves with the frame: an
        equivariant augmentation. The motor still sees the frames unshifted, so the absolute positions
        the joint targets depend on stay intact (shifting the motor's input too, ``augment_shift``, hurt)."""
        shift = int(self.cfg["where_shift"]) if self.training else 0
        if not shift:
            return where_loss(self.where(fwd["z"]), inp["mask"])
        vis = inp["vis"]
        x, mask = (v.unsqueeze(1) for v in (vis["x"], vis["mask"]))  # [N, 1, ...]: one shift per frame
        x, mask = (v.squeeze(1) for v in random_shift([x, mask], shift))
        mu, _ = self.encoder(x, vis["bow"])
        return where_loss(self.where(mu), mask)

    def _adversarial(self, inp: dict[str, Any], fwd: dict[str, Any]) -> dict[str, torch.Tensor]:
        """L_GD and L_fea (eqs. 10-11) through a frozen D, each summed over D's heads."""
        d, vis = self.discriminator, inp["vis"]
        use_fea = self.weights["fea"] > 0
        losses = {"gd": 0.0, **({"fea": 0.0} if use_fea else {})}
        with _held(d):  # gradients flow to x', m' but no D weight gradients are computed
            for kind, real, prime in self._heads(inp, fwd, "prime"):
                if kind == "masked" and fwd.get("m_judged") is not None:
                    prime = fwd["m_judged"]  # masked_gd=encoder: the same m', through a held G
                out = d(prime, kind)
                # eq. 10, L_GD: D names the command's object s and colour c in G's X'
                losses["gd"] = losses["gd"] + _class_loss(out, vis["object"], vis["colour"])
                if use_fea:
                    # eq. 11, L_fea: ||f_D(x) - f_D(x')||^2 (+ the same for m, m'), per feature
                    with torch.no_grad():
                        target = d(real, kind).features
                    losses["fea"] = losses["fea"] + F.mse_loss(out.features, target)
        return losses

    # ---- Lightning ----

    def configure_optimizers(self):
        o = self.cfg["optim"]
        adam = dict(lr=o["lr"], betas=tuple(o["betas"]), weight_decay=o["weight_decay"])
        g_params = [p for n, p in self.named_parameters() if not n.startswith("discriminator.")]
        opts = [torch.optim.Adam(g_params, **adam)]
        if self.discriminator is not None:
            opts.insert(0, torch.optim.Adam(self.discriminator.parameters(), **adam))
        if o["scheduler"] == "cosine":
            return opts, [torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=self.cfg["epochs"]) for opt in opts]
        return opts

    def clip_parts(self, opt: torch.optim.Optimizer) -> None:
        """Clip the gradients of ``opt``'s parameters part by part (D, E, G, motor; ``optim.grad_clip`` each).

        When D wins, G's gradient norm reaches the thousands (one measured batch: 4500 for the
        whole G step); one norm over E, G and the motor net then rescaled every part by that
        spike, step by step, instead of only G.
        """
        clip = self.cfg["optim"]["grad_clip"]
        if not clip:
            return
        owned = {id(p) for g in opt.param_groups for p in g["params"]}
        for part in (self.discriminator, self.encoder, self.generator, self.motor):
            params = [] if part is None else [p for p in part.parameters() if id(p) in owned and p.grad is not None]
            if params:
                torch.nn.utils.clip_grad_norm_(params, clip)

    def _step(self, opt, loss: torch.Tensor) -> None:
        opt.zero_grad()
        self.manual_backward(loss)  # precision 32 or bf16 (no grad scaler): the grads are unscaled here
        self.clip_parts(opt)
        opt.step()

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        opts = self.optimizers()
        opts = opts if isinstance(opts, list) else [opts]
        inp = self.inputs(batch)
        fwd = self.visual_forward(inp)
        logs: dict[str, torch.Tensor] = {}
        if self.discriminator is not None:
            d_losses = self.discriminator_losses(inp, fwd)
            self._step(opts[0], d_losses["d"])
            logs.update(d_losses)
        g_losses = self.generator_losses(inp, fwd)
        self._step(opts[-1], g_losses["g"])
        logs.update(g_losses)
        self.batches_seen += 1
        # Loggers only write every log_every_n_steps batches; self.log costs ~1 ms a call, so log only then.
        every = self.trainer.log_every_n_steps
        if every and int(self.batches_seen) % every == 0:
            metrics = {f"train/loss_{k}": v.detach() for k, v in logs.items()}
            self.log_dict(metrics | {"train/batches": self.batches_seen.float()}, batch_size=inp["B"])

    def on_train_epoch_end(self) -> None:
        schedulers = self.lr_schedulers()
        for s in schedulers if isinstance(schedulers, list) else [] if schedulers is None else [schedulers]:
            s.step()

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        """Motor NLL and the action MSE (denormalised, rad; gripper in [0, 1]) of the mode, z = mu; with
        G, how well it rebuilds each window's last frame (``models.reconstruction_metrics``: x' PSNR and
        m' centroid distance, each beside its baseline; medians per batch, averaged over batches); with
        L_where, how far its read-out of z is from the teacher's mask centroid (``where_metrics``)."""
        frames = batch["frames"]
        b, t = frames.shape[:2]
        bow = self.command_input(batch["bow"]).repeat_interleave(t, 0)
        mu, _ = self.encoder(frames.flatten(0, 1), bow)
        states = batch["states"] if self.cfg["use_state"] else None
        params, _ = self.motor(mu.view(b, t, -1), joint_state=states)
        nll = params.nll(batch["targets"]).mean()
        mse = self.action_error(params, batch["targets"])
        self.log_dict({"val/motor_nll": nll, "val/action_mse": mse.mean()}, prog_bar=True, batch_size=b)
        other = None if self.blind else other_command(batch["bow"])
        if other is not None:
            # Does the policy read the command? The same windows with another command's words: a policy
            # that ignores I_c loses nothing (command_gap ~ 0); one that follows it acts for the other object.
            bow_o, keep = other
            swapped = self.action_error(self.motor_params(frames[keep], bow_o[keep], batch, keep), batch["targets"][keep])
            self.log("val/command_gap", (swapped - mse[keep]).mean(), batch_size=int(keep.sum()))
        last = torch.arange(b, device=frames.device) * t + t - 1  # each window's last frame
        if self.generator is not None:
            x_prime, m_prime = self.generator(mu[last], bow[last])
            m = batch["masks"].flatten(0, 1)[last] if self.cfg["use_masks"] else None
            rec = reconstruction_metrics(frames.flatten(0, 1)[last], x_prime, m, m_prime)
            self.log_dict({f"val/{k}": v for k, v in rec.items()}, batch_size=b)
        if self.where is not None:  # does z say where the named object is (E's side of m')?
            where = where_metrics(self.where(mu[last]), batch["mask"].flatten(0, 1)[last])
            self.log_dict({f"val/{k}": v for k, v in where.items()}, batch_size=b)

    # ---- helpers for figures and the agent ----

    def motor_params(self, frames: torch.Tensor, bow: torch.Tensor, batch: Mapping[str, torch.Tensor],
                     keep: torch.Tensor | None = None) -> Any:
        """The motor net's MDN over windows ``frames`` [B, T, ...] under the command words ``bow`` [B, V]
        (z = mu; ``keep`` selects the batch's joint states for use_state models)."""
        b, t = frames.shape[:2]
        mu, _ = self.encoder(frames.flatten(0, 1), self.command_input(bow).repeat_interleave(t, 0))
        states = None
        if self.cfg["use_state"]:
            states = batch["states"] if keep is None else batch["states"][keep]
        return self.motor(mu.view(b, t, -1), joint_state=states)[0]

    def action_error(self, params: Any, targets: torch.Tensor) -> torch.Tensor:
        """Squared error of the MDN's mode against the expert's targets, denormalised (rad; gripper in
        [0, 1]), averaged per window: [B]."""
        return (self.denormalise_target(params.mode()) - self.denormalise_target(targets)).pow(2).flatten(1).mean(1)

    def denormalise_target(self, target: torch.Tensor) -> torch.Tensor:
        """The motor net's output in rad (gripper in [0, 1]): a joint target, or with delta targets the
        target minus the measured joints (the error of either is the joint target's error)."""
        return target * self.target_std + self.target_mean

    def normalise(self, joints: torch.Tensor) -> torch.Tensor:
        return (joints - self.joint_mean) / self.joint_std

    @torch.no_grad()
    def reconstruct(self, frames: torch.Tensor, bow: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(x', m') = G(mu(E(x, I_c))) in eval mode, for frames [N, 3, H, W] in [-1, 1] and the
        command's bow [N, V] (a blind policy replaces it, :meth:`command_input`).

        m' is None without the masked branch; the module's train/eval mode is restored afterwards.
        """
        if self.generator is None:
            raise ValueError(f"model {self.cfg['name']} has no generator (use_generator=false): nothing to reconstruct")
        was_training = self.training
        self.eval()
        bow = self.command_input(bow)
        try:
            mu, _ = self.encoder(frames, bow)
            return self.generator(mu, bow)
        finally:
            self.train(was_training)


def load_policy(path: str | Path, flag: str = "ckpt") -> LitPolicy:
    """The LitPolicy saved in ``path``, rebuilt from its own hyper-parameters (eval mode); a clear error
    naming ``flag`` before any work when the file is missing, unreadable or another kind (a teacher)."""
    ckpt = read_checkpoint(path, "policy", flag=flag)
    hparams = ckpt["hyper_parameters"]
    module = LitPolicy(model=hparams["model"], data_info=hparams["data_info"])
    module.load_state_dict(ckpt["state_dict"])
    return module.eval()
