"""LitPolicy and its four configs under a real lightning.Trainer on tiny synthetic windows (32 x 32).

The windows follow the "Batches" contract (docs/ARCHITECTURE.md): a coloured
square moves across the frame and the joint targets are a function of its
position, so the motor NLL and the reconstruction can fall within a few steps.
"""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torch.utils.data import DataLoader

from tfa_lightning.core.commands import COLOUR_CLASSES, COMMANDS, MAX_TOKENS, OBJECT_CLASSES, VOCAB
from tfa_lightning.lit.policy import LitPolicy
from tfa_lightning.rollout.agent import PolicyAgent, agent_from_spec, agent_spec
from tfa_lightning.rollout.policies import load_policy_checkpoint, policy_model

torch.set_num_threads(1)
CONF = Path(__file__).resolve().parents[1] / "conf"
MODELS = ("tfa", "vae", "wo_tfa", "just_encoder")
SIZE, T = 32, 4
JOINT_STATS = {"mean": [0.1 * i for i in range(7)] + [0.5], "std": [0.3] * 7 + [0.4]}
DATA_INFO = {
    "vocab_size": len(VOCAB), "n_objects": len(OBJECT_CLASSES), "n_colours": len(COLOUR_CLASSES),
    "image_size": SIZE, "joint_stats": JOINT_STATS,
}  # fmt: skip


def model_config(name: str, **overrides) -> dict:
    """conf/model/<name>.yaml composed by Hydra through train.yaml at scale=tiny."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"model={name}", "scale=tiny"])
    model = OmegaConf.to_container(cfg.model, resolve=True)
    model["optim"]["lr"] = 1e-3  # a few steps must show the losses falling
    for key, value in overrides.items():
        model[key] = value
    return model


def windows(n: int, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    """n window samples per the contract; the masked frame keeps only the square (the 'target')."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        command = COMMANDS[6 + i % 4]  # the push commands
        frames = np.full((T, 3, SIZE, SIZE), -0.6, np.float32)
        masks = np.full((T, 3, SIZE, SIZE), -1.0, np.float32)
        y0, x0 = rng.integers(2, SIZE - 12, size=2)
        targets = np.zeros((T, 8), np.float32)
        for t in range(T):
            x = x0 + 2 * t
            colour = np.array([0.9, -0.5, 0.2 * (i % 4)], np.float32)[:, None, None]
            frames[t, :, y0 : y0 + 8, x : x + 8] = colour
            masks[t, :, y0 : y0 + 8, x : x + 8] = colour
            targets[t] = np.tanh(np.array([x, y0, x - y0, 1, -1, x / 2, y0 / 2, t]) / 10.0) * 2
        states = np.roll(targets, 1, axis=0)
        out.append({
            "frames": torch.from_numpy(frames), "masks": torch.from_numpy(masks),
            "bow": torch.from_numpy(command.bag_of_words()), "tokens": torch.from_numpy(command.tokens()),
            "object": torch.tensor(command.object_id), "colour": torch.tensor(command.colour_id),
            "states": torch.from_numpy(states), "targets": torch.from_numpy(targets),
        })  # fmt: skip
    assert out[0]["tokens"].shape == (MAX_TOKENS,)
    return out


def trainer(**kw) -> pl.Trainer:
    args = dict(
        accelerator="cpu", devices=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
        enable_model_summary=False, num_sanity_val_steps=0, log_every_n_steps=1,
    )  # fmt: skip
    args.update(kw)
    return pl.Trainer(**args)


class Losses(pl.Callback):
    def __init__(self) -> None:
        self.history: list[dict[str, float]] = []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        m = trainer.callback_metrics
        self.history.append({k[len("train/loss_") :]: float(v) for k, v in m.items() if k.startswith("train/loss_")})


EXPECTED_TERMS = {
    "tfa": {"real", "fake", "noise", "d", "gd", "rec", "prior", "motor", "g"},
    "vae": {"rec", "prior", "motor", "g"},
    "wo_tfa": {"real", "fake", "noise", "d", "gd", "rec", "prior", "motor", "g"},
    "just_encoder": {"motor", "g"},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_each_model_trains_and_its_losses_fall(name):
    torch.manual_seed(0)
    cfg = model_config(name)
    assert cfg["name"] == name and cfg["image_size"] == SIZE and cfg["width"] == 8
    assert cfg["use_masks"] is (name in ("tfa", "vae")) and ("teacher" in cfg) is cfg["use_masks"]
    data = windows(8)
    if not cfg["use_masks"]:
        for w in data:
            del w["masks"]  # no teacher for this model: the DataModule gives no masks
    module = LitPolicy(cfg, DATA_INFO)
    losses = Losses()
    loader = DataLoader(data, batch_size=4, shuffle=True, generator=torch.Generator().manual_seed(0))
    trainer(max_epochs=12, callbacks=[losses]).fit(module, loader, DataLoader(data[:4], batch_size=4))
    hist = losses.history
    assert set(hist[0]) == EXPECTED_TERMS[name]
    assert all(np.isfinite(v) for h in hist for v in h.values())
    for term in ("motor", "rec") if cfg["use_generator"] else ("motor",):
        start, end = np.mean([h[term] for h in hist[:3]]), np.mean([h[term] for h in hist[-3:]])
        assert end < start, f"{name}: loss_{term} did not fall ({start:.3f} -> {end:.3f})"
    assert int(module.batches_seen) == len(hist) == 24
    assert module.trainer.global_step == 24 * (2 if cfg["use_discriminator"] else 1)  # why we count ourselves
    metrics = module.trainer.callback_metrics
    assert np.isfinite(float(metrics["val/action_mse"]))
    # G's reconstructions are measured on validation windows (issue 13), the masked branch's with it
    logged = {k for k in metrics if k.startswith(("val/x_", "val/m_"))}
    assert logged == ({"val/x_psnr", "val/x_psnr_mean_frame"} if cfg["use_generator"] else set()) | (
        {"val/m_centroid_px", "val/m_centroid_px_mean"} if cfg["use_generator"] and cfg["use_masks"] else set())
    assert all(np.isfinite(float(metrics[k])) for k in logged)


def _batch(n: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    data = windows(n, seed)
    return {k: torch.stack([w[k] for w in data]) for k in data[0]}


def _losses(module: LitPolicy, batch: dict[str, torch.Tensor]) -> tuple[dict[str, torch.Tensor], dict]:
    """Every loss term of one batch (D's and G's), without a step; the same G(z ~ N(0, I)) draw each call."""
    torch.manual_seed(1)
    with torch.no_grad():
        inp = module.inputs(batch)
        fwd = module.visual_forward(inp)
        losses = module.generator_losses(inp, fwd)
        if module.discriminator is not None:
            losses |= module.discriminator_losses(inp, fwd)
    return losses, fwd


def test_vae_gan_losses_are_the_papers_equations():
    """Each term of L_D and L_G (eqs. 7-14) against a direct computation from E, G, D and the motor net."""
    torch.manual_seed(0)
    cfg = model_config("tfa")
    weights = {"real": 0.5, "fake": 2.0, "noise": 0.3, "gd": 0.1, "rec": 1.5, "rec_masked": 40.0, "prior": 0.25,
               "motor": 0.7, "fea": 0.2}
    cfg["loss_weights"] = weights
    module = LitPolicy(cfg, DATA_INFO).eval()  # BatchNorm on running statistics and z = mu: repeatable calls
    batch = _batch()
    losses, fwd = _losses(module, batch)

    b, t = batch["frames"].shape[:2]
    x, m = batch["frames"].flatten(0, 1), batch["masks"].flatten(0, 1)
    bow = batch["bow"].repeat_interleave(t, 0)
    s, c = batch["object"].repeat_interleave(t), batch["colour"].repeat_interleave(t)
    fake_s, fake_c = torch.full_like(s, len(OBJECT_CLASSES)), torch.full_like(c, len(COLOUR_CLASSES))
    D = module.discriminator

    def nll(image, kind, objects, colours):  # -log P_D(s | X) - log P_D(c | X), from D's logits
        out = D(image, kind)
        return -(out.object_logits.log_softmax(1)[torch.arange(len(objects)), objects].mean()
                 + out.colour_logits.log_softmax(1)[torch.arange(len(colours)), colours].mean())

    with torch.no_grad():
        mu, logvar = module.encoder(x, bow)
        x_prime, m_prime = module.generator(mu, bow)
        x_noise, m_noise = fwd["x_noise"], fwd["m_noise"]  # G(z ~ N(0, I)): the module's own draw
        torch.testing.assert_close(fwd["x_prime"], x_prime)
        torch.testing.assert_close(fwd["m_prime"], m_prime)
        params, _ = module.motor(mu.view(b, t, -1))
        mixture = torch.distributions.MixtureSameFamily(
            torch.distributions.Categorical(logits=params.log_alpha),
            torch.distributions.Independent(torch.distributions.Normal(params.mu, params.sigma[..., None]), 1),
        )
        expected = {
            "real": nll(x, "full", s, c) + nll(m, "masked", s, c),  # eq. 7
            "fake": nll(x_prime, "full", fake_s, fake_c) + nll(m_prime, "masked", fake_s, fake_c),  # eq. 8
            "noise": nll(x_noise, "full", fake_s, fake_c) + nll(m_noise, "masked", fake_s, fake_c),  # eq. 9
            "gd": nll(x_prime, "full", s, c) + nll(m_prime, "masked", s, c),  # eq. 10
            "fea": ((D(x, "full").features - D(x_prime, "full").features) ** 2).mean()
            + ((D(m, "masked").features - D(m_prime, "masked").features) ** 2).mean(),  # eq. 11
            "prior": (0.5 * (mu**2 + logvar.exp() - 1 - logvar)).sum(1).mean() / (3 * SIZE * SIZE),  # eq. 12
            "rec": ((x_prime - x) ** 2).mean() + 40.0 * ((m_prime - m) ** 2).mean(),  # eq. 13, the m term weighted
            "motor": -mixture.log_prob(batch["targets"]).mean(),  # eq. 14
        }
    for term, value in expected.items():
        torch.testing.assert_close(losses[term], value, rtol=1e-5, atol=1e-6, msg=term)
    torch.testing.assert_close(losses["d"], sum(weights[k] * expected[k] for k in ("real", "fake", "noise")))
    torch.testing.assert_close(losses["g"], sum(weights[k] * expected[k]
                                                for k in ("gd", "fea", "prior", "rec", "motor")))


@pytest.mark.parametrize("name", ["tfa", "wo_tfa"])
def test_only_tfa_feeds_m_into_l_rec_and_d_masked_head(name):
    """Other masks m change exactly the terms that read m under tfa (L_real, L_rec, L_fea) and nothing
    under wo_tfa; D's masked head enters every adversarial term of tfa, and wo_tfa has none."""
    torch.manual_seed(0)
    cfg = model_config(name)
    cfg["loss_weights"]["fea"] = 1.0
    module = LitPolicy(cfg, DATA_INFO).eval()
    batch = _batch()
    other = dict(batch, masks=torch.rand_like(batch["masks"]) * 2 - 1)
    before, fwd = _losses(module, batch)
    after, _ = _losses(module, other)
    changed = {k for k in before if not torch.allclose(before[k], after[k])}
    if name == "wo_tfa":
        assert changed == set() and set(module.discriminator.heads) == {"full"} and fwd["m_prime"] is None
        return
    assert changed == {"real", "rec", "fea", "d", "g"}
    m_term = lambda masks: torch.nn.functional.mse_loss(fwd["m_prime"], masks.flatten(0, 1))  # noqa: E731
    torch.testing.assert_close(after["rec"] - before["rec"], m_term(other["masks"]) - m_term(batch["masks"]))
    assert set(module.discriminator.heads) == {"full", "masked"}
    with torch.no_grad():
        module.discriminator.heads["masked"].weight.mul_(0.5)
    halved, _ = _losses(module, batch)  # L_fea reads D's shared features f_D, not its heads
    assert all(not torch.allclose(before[k], halved[k]) for k in ("real", "fake", "noise", "gd"))
    assert all(torch.equal(before[k], halved[k]) for k in ("fea", "rec", "prior", "motor"))


def test_a_blind_policy_acts_the_same_whatever_the_command(tmp_path):
    """model.blind: E and G get a constant instead of the command, in training and in the agent; the switch
    is in the checkpoint. The same weights reading the command act differently per command."""
    torch.manual_seed(0)
    blind = LitPolicy(model_config("tfa_blind"), DATA_INFO)
    path = tmp_path / "blind.ckpt"
    torch.save({"state_dict": blind.state_dict(), "hyper_parameters": dict(blind.hparams)}, path)
    assert policy_model({"kind": "checkpoint", "path": str(path)})["blind"] is True
    loaded = load_policy_checkpoint(path)  # what eval.py and the final evaluation rebuild
    frames = _frames(4)

    def actions(module: LitPolicy, command) -> np.ndarray:
        agent = PolicyAgent(module)
        agent.reset(command)
        return np.stack([agent.act(f) for f in frames])

    push = COMMANDS[6:10]
    acted = [actions(loaded, c) for c in push]
    assert all(np.array_equal(a, acted[0]) for a in acted[1:])
    reading = LitPolicy(model_config("tfa"), DATA_INFO)
    reading.load_state_dict(blind.state_dict())
    assert not np.allclose(actions(reading, push[0]), actions(reading, push[1]))
    # Training windows: two batches that differ only in their command give E the same input.
    batch = _batch()
    relabelled = dict(batch, bow=batch["bow"].roll(1, dims=0))
    assert not torch.equal(batch["bow"], relabelled["bow"])
    loaded.eval()
    with torch.no_grad():
        z = [loaded.visual_forward(loaded.inputs(b))["mu"] for b in (batch, relabelled)]
    torch.testing.assert_close(z[0], z[1])
    # A checkpoint from before the switch existed reads the command.
    old = model_config("tfa")
    del old["blind"]
    assert LitPolicy(old, DATA_INFO).blind is False


class StepSpy(pl.Callback):
    """Snapshots parameters before each optimizer step and after the batch: who moved in which step."""

    def __init__(self) -> None:
        self.snapshots: list[dict[str, torch.Tensor]] = []
        self.grads_at_d_step: dict[str, bool] = {}
        self.d_grads: list[dict[str, torch.Tensor]] = []

    def _snap(self, module) -> dict[str, torch.Tensor]:
        return {n: p.detach().clone() for n, p in module.named_parameters()}

    def on_before_optimizer_step(self, trainer, pl_module, optimizer) -> None:
        if not self.snapshots:
            self.grads_at_d_step = {
                n: p.grad is not None and bool(p.grad.abs().sum() > 0) for n, p in pl_module.named_parameters()
            }
        self.snapshots.append(self._snap(pl_module))
        self.d_grads.append({n: p.grad.clone() for n, p in pl_module.discriminator.named_parameters()})

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self.snapshots.append(self._snap(pl_module))


def test_d_step_updates_only_d_and_g_step_only_e_g_motor():
    torch.manual_seed(0)
    module = LitPolicy(model_config("tfa", loss_weights={**model_config("tfa")["loss_weights"], "fea": 1.0}), DATA_INFO)
    spy = StepSpy()
    trainer(max_epochs=1, limit_train_batches=1, callbacks=[spy]).fit(module, DataLoader(windows(4), batch_size=4))
    before_d, before_g, after = spy.snapshots
    is_d = {n: n.startswith("discriminator.") for n in before_d}
    moved_d = {n for n in before_d if not torch.equal(before_d[n], before_g[n])}
    moved_g = {n for n in before_d if not torch.equal(before_g[n], after[n])}
    assert moved_d and all(is_d[n] for n in moved_d)
    assert moved_g and not any(is_d[n] for n in moved_g)
    assert {n.split(".")[0] for n in moved_g} == {"encoder", "generator", "motor"}
    # the D step's backward reached D only (fakes detached)
    assert not any(g for n, g in spy.grads_at_d_step.items() if not is_d[n])
    # the G step's backward went through a frozen D: D's gradients are still the D step's
    assert all(torch.equal(spy.d_grads[0][n], spy.d_grads[1][n]) for n in spy.d_grads[0])


def test_grad_clip_is_per_part_and_the_noise_pass_leaves_g_running_stats_alone():
    torch.manual_seed(0)
    module = LitPolicy(model_config("tfa"), DATA_INFO).train()
    batch = {k: torch.stack([w[k] for w in windows(4)]) for k in windows(1)[0]}
    inp = module.inputs(batch)
    # What G's running statistics become after G(E(x)) alone ...
    norms = [m for m in module.generator.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    assert norms
    start = [m.running_mean.clone() for m in norms]
    torch.manual_seed(1)
    with torch.no_grad():
        mu, logvar = module.encoder(inp["x"], inp["bow"])
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
        index = inp["vis"]["index"]
        module.generator(z if index is None else z[index], inp["vis"]["bow"])
    alone = [m.running_mean.clone() for m in norms]
    for m, s in zip(norms, start):
        m.running_mean.copy_(s)
    # ... is what they are after the whole visual forward, G(z ~ N(0, I)) for L_noise included.
    torch.manual_seed(1)
    with torch.no_grad():
        module.visual_forward(inp)
    for a, m in zip(alone, norms):
        torch.testing.assert_close(m.running_mean, a)
    # Clipping: a huge gradient on G leaves E's and the motor's gradients as they were.
    opt = torch.optim.SGD([p for n, p in module.named_parameters() if not n.startswith("discriminator.")], lr=0.1)
    for p in module.parameters():
        p.grad = torch.full_like(p, 1e-4)
    for p in module.generator.parameters():
        p.grad = torch.full_like(p, 1e3)
    module.clip_parts(opt)
    clip = module.cfg["optim"]["grad_clip"]
    norm = lambda part: float(torch.sqrt(sum((p.grad**2).sum() for p in part.parameters())))  # noqa: E731
    assert norm(module.generator) == pytest.approx(clip, rel=1e-4)
    assert all(torch.all(p.grad == 1e-4) for p in [*module.encoder.parameters(), *module.motor.parameters()])


def test_visual_frames_and_res_blocks_make_a_cheaper_model_that_trains():
    torch.manual_seed(0)
    cfg = model_config("tfa", visual_frames=2, res_blocks=0, epochs=4)
    cfg["optim"]["scheduler"] = "cosine"
    module = LitPolicy(cfg, DATA_INFO)
    full = LitPolicy(model_config("tfa"), DATA_INFO)
    assert sum(p.numel() for p in module.parameters()) < sum(p.numel() for p in full.parameters())
    batch = next(iter(DataLoader(windows(3), batch_size=3)))
    inp = module.inputs(batch)
    vis = inp["vis"]
    assert inp["x"].shape[0] == 3 * T and vis["x"].shape[0] == vis["m"].shape[0] == 3 * 2
    window, step = vis["index"] // T, vis["index"] % T
    assert torch.equal(window, torch.tensor([0, 0, 1, 1, 2, 2]))  # two distinct frames of every window
    assert (step.view(3, 2)[:, 0] != step.view(3, 2)[:, 1]).all()
    torch.testing.assert_close(vis["x"], batch["frames"][window, step])
    torch.testing.assert_close(vis["m"], batch["masks"][window, step])
    assert torch.equal(vis["object"], batch["object"][window])
    losses = Losses()
    trainer(max_epochs=2, callbacks=[losses]).fit(module, DataLoader(windows(8), batch_size=4))
    assert len(losses.history) == 4 and all(np.isfinite(v) for h in losses.history for v in h.values())
    for opt in module.optimizers():  # the cosine schedule, stepped per epoch by hand: half-way after 2 of 4
        assert opt.param_groups[0]["lr"] == pytest.approx(0.5 * cfg["optim"]["lr"])


def _eval_outputs(module: LitPolicy, frames: np.ndarray) -> np.ndarray:
    agent = PolicyAgent(module, keep_reconstructions=module.generator is not None)
    agent.reset(COMMANDS[8])
    return np.stack([agent.act(f) for f in frames])


def _frames(n: int, size: int = SIZE) -> np.ndarray:
    w = windows(1, seed=3)[0]["frames"][:n]
    x = ((w.permute(0, 2, 3, 1).numpy() + 1) * 127.5).astype(np.uint8)
    return np.stack([np.array(torch.nn.functional.interpolate(torch.from_numpy(f).permute(2, 0, 1)[None].float(),
                                                              size=size).round().byte()[0].permute(1, 2, 0))
                     for f in x])


def test_policy_agent_actions_scale_state_and_reconstructions():
    torch.manual_seed(0)
    module = LitPolicy(model_config("tfa"), DATA_INFO)
    trainer(max_epochs=1, limit_train_batches=2).fit(module, DataLoader(windows(8), batch_size=4))
    agent = PolicyAgent(module, keep_reconstructions=True)
    with pytest.raises(RuntimeError, match="reset"):
        agent.act(_frames(1)[0])
    frames = _frames(4)
    agent.reset(COMMANDS[8])
    first = np.stack([agent.act(f) for f in frames])
    assert first.shape == (4, 8) and first.dtype == np.float32 and np.isfinite(first).all()
    mean, std = np.array(JOINT_STATS["mean"]), np.array(JOINT_STATS["std"])
    assert (np.abs(first - mean) < 10 * std).all()  # denormalised: joint units, not normalised ones
    x_prime, m_prime = agent.last_reconstruction
    assert x_prime.shape == m_prime.shape == (SIZE, SIZE, 3) and x_prime.dtype == np.uint8
    assert not np.allclose(first[0], first[1:])  # the LSTM state moves on
    agent.reset(COMMANDS[8])
    again = np.stack([agent.act(f) for f in frames])
    np.testing.assert_array_equal(first, again)  # reset clears the state
    agent.reset(COMMANDS[8])
    big = np.stack([agent.act(f) for f in _frames(4, size=48)])  # other frame sizes are resized
    assert big.shape == (4, 8) and np.isfinite(big).all()
    sampler = PolicyAgent(module, action="sample")
    sampler.reset(COMMANDS[8])
    draws = np.stack([sampler.act(frames[0]) for _ in range(2)])
    assert np.isfinite(draws).all() and not np.allclose(draws[0], draws[1])
    peak = PolicyAgent(module, action="peak")  # deterministic, and one of the component means
    acts = []
    for _ in range(2):
        peak.reset(COMMANDS[8])
        acts.append(np.stack([peak.act(f) for f in frames]))
    np.testing.assert_array_equal(*acts)
    assert np.isfinite(acts[0]).all() and not np.allclose(acts[0], first)  # another rule than the mode
    with pytest.raises(ValueError, match="action='best'.*mode"):
        PolicyAgent(module, action="best")


def test_a_delta_target_policy_acts_the_measured_joints_plus_its_delta():
    """data.targets=delta: the motor net's output is denormalised with the delta statistics and added to the
    measured joints, so the agent needs the state; the same weights with absolute targets act the output alone."""
    torch.manual_seed(0)
    delta_stats = {"mean": [0.01] * 7 + [0.0], "std": [0.05] * 7 + [0.1]}
    info = {**DATA_INFO, "targets": "delta", "target_stats": delta_stats}
    module = LitPolicy(model_config("just_encoder"), info).eval()
    plain = LitPolicy(model_config("just_encoder"), DATA_INFO).eval()
    plain.load_state_dict(module.state_dict())
    frames = _frames(3)
    agent, absolute = PolicyAgent(module), PolicyAgent(plain)
    assert agent.needs_state and not absolute.needs_state
    agent.reset(COMMANDS[8])
    absolute.reset(COMMANDS[8])
    with pytest.raises(ValueError, match="data.targets=delta"):
        agent.act(frames[0])
    agent.reset(COMMANDS[8])
    state = np.linspace(-1.0, 1.0, 8).astype(np.float32)
    for f in frames:
        normalised = (absolute.act(f) - np.array(JOINT_STATS["mean"])) / np.array(JOINT_STATS["std"])
        want = state + normalised * np.array(delta_stats["std"]) + np.array(delta_stats["mean"])
        np.testing.assert_allclose(agent.act(f, state=state), want, rtol=1e-5, atol=1e-5)


def test_checkpoint_round_trip_and_agent_spec(tmp_path):
    torch.manual_seed(0)
    module = LitPolicy(model_config("wo_tfa"), DATA_INFO)
    data = [{k: v for k, v in w.items() if k != "masks"} for w in windows(8)]
    tr = trainer(max_epochs=1, limit_train_batches=2, default_root_dir=tmp_path)
    tr.fit(module, DataLoader(data, batch_size=4))
    path = tmp_path / "policy.ckpt"
    tr.save_checkpoint(path)
    loaded = LitPolicy.load_from_checkpoint(path, weights_only=True)
    assert loaded.hparams["data_info"]["joint_stats"] == JOINT_STATS and int(loaded.batches_seen) == 2
    frames = _frames(3)
    expected = _eval_outputs(module, frames)
    np.testing.assert_array_equal(_eval_outputs(loaded, frames), expected)
    rebuilt = agent_from_spec(agent_spec(module))
    rebuilt.reset(COMMANDS[8])
    np.testing.assert_array_equal(np.stack([rebuilt.act(f) for f in frames]), expected)
    x_prime, m_prime = loaded.reconstruct(torch.zeros(2, 3, SIZE, SIZE), torch.zeros(2, len(VOCAB)))
    assert x_prime.shape == (2, 3, SIZE, SIZE) and m_prime is None  # w/o TFA has no masked branch


def test_checkpoints_from_before_the_action_rule_keep_theirs():
    """sample_actions true / false (checkpoints before model.action) load as a draw / the mode."""
    for old, rule in ((True, "sample"), (False, "mode")):
        cfg = model_config("just_encoder")
        del cfg["action"]
        module = LitPolicy({**cfg, "sample_actions": old}, DATA_INFO)
        assert module.cfg["action"] == rule and "sample_actions" not in module.hparams["model"]
        assert PolicyAgent(module).action == rule


def test_clear_errors():
    with pytest.raises(ValueError, match="model.action='top'"):
        LitPolicy(model_config("tfa", action="top"), DATA_INFO)
    with pytest.raises(ValueError, match="image_size"):
        LitPolicy(model_config("tfa"), {**DATA_INFO, "image_size": 64})
    with pytest.raises(ValueError, match="use_generator"):
        LitPolicy(model_config("just_encoder", use_discriminator=True), DATA_INFO)
    with pytest.raises(ValueError, match="tfa_blind"):  # a blind policy is never labelled like the one that reads
        LitPolicy(model_config("tfa", blind=True), DATA_INFO)
    module = LitPolicy(model_config("tfa"), DATA_INFO)
    batch = next(iter(DataLoader([{k: v for k, v in w.items() if k != "masks"} for w in windows(2)], batch_size=2)))
    with pytest.raises(KeyError, match="masks"):
        module.inputs(batch)
    with pytest.raises(ValueError, match="no generator"):
        LitPolicy(model_config("just_encoder"), DATA_INFO).reconstruct(batch["frames"][:, 0], batch["bow"])


def test_agent_context_reads_the_training_window_from_a_zero_state():
    """With agent_context = W, the action at step t is the motor net's output at the last position of the
    window of the last W frames, run from a zero LSTM state: exactly what training windows look like."""
    torch.manual_seed(0)
    module = LitPolicy(model_config("just_encoder", agent_context=3), DATA_INFO).eval()
    frames = _frames(6)
    agent = PolicyAgent(module)
    agent.reset(COMMANDS[8])
    acted = np.stack([agent.act(f) for f in frames])
    bow = torch.from_numpy(COMMANDS[8].bag_of_words())[None]
    with torch.no_grad():
        x = torch.from_numpy(frames).permute(0, 3, 1, 2).float() / 127.5 - 1.0
        mu, _ = module.encoder(x, bow.expand(len(frames), -1))
        for t in range(len(frames)):
            window = mu[max(0, t - 2): t + 1][None]
            params, _ = module.motor(window)
            expected = module.denormalise_target(params.mode()[:, -1])[0].numpy()
            np.testing.assert_allclose(acted[t], expected, rtol=1e-5, atol=1e-6)
    carried = PolicyAgent(LitPolicy(model_config("just_encoder", agent_context=None), DATA_INFO).eval())
    carried.module.load_state_dict(module.state_dict())
    carried.reset(COMMANDS[8])
    longer = np.stack([carried.act(f) for f in frames])
    np.testing.assert_allclose(longer[:3], acted[:3], rtol=1e-5, atol=1e-6)  # the same until the window is full
    assert not np.allclose(longer[3:], acted[3:])  # then the carried state remembers more


def test_target_weighted_m_term_and_l_where_are_their_formulas_and_l_where_learns():
    """masked_rec=target weights ||m' - m||^2 by the teacher's mask; L_where (beyond the paper) reads the
    mask's centroid out of z. Both are the stated formulas, L_where falls in training, and each asks for
    what it needs with a clear error."""
    from tfa_lightning.lit.policy import masked_rec_loss, where_loss
    from tfa_lightning.models.reconstruction_metrics import weighted_centroid

    def with_mask(ws):
        return [w | {"mask": (w["masks"] > -1).all(1).float()} for w in ws]  # the square: where m keeps x

    torch.manual_seed(0)
    weights = {**model_config("tfa")["loss_weights"], "where": 2.0, "rec_masked": 3.0}
    module = LitPolicy(model_config("tfa", masked_rec="target", loss_weights=weights), DATA_INFO).eval()
    batch = next(iter(DataLoader(with_mask(windows(4)), batch_size=4)))
    losses, fwd = _losses(module, batch)
    mask = batch["mask"].flatten(0, 1)
    centroid = weighted_centroid(mask) / (SIZE - 1) * 2 - 1
    torch.testing.assert_close(losses["where"], ((module.where(fwd["z"]) - centroid) ** 2).mean())
    torch.testing.assert_close(losses["where"], where_loss(module.where(fwd["z"]), mask))
    x, m = batch["frames"].flatten(0, 1), batch["masks"].flatten(0, 1)
    torch.testing.assert_close(losses["rec"], ((fwd["x_prime"] - x) ** 2).mean()
                               + 3.0 * masked_rec_loss(fwd["m_prime"], m, mask))
    assert float(masked_rec_loss(fwd["m_prime"], m, mask)) != pytest.approx(float(((fwd["m_prime"] - m) ** 2).mean()))

    uniform = LitPolicy(model_config("tfa", loss_weights=weights), DATA_INFO).eval()  # L_where alone
    losses, fwd = _losses(uniform, batch)
    torch.testing.assert_close(losses["rec"], ((fwd["x_prime"] - x) ** 2).mean() + 3.0 * ((fwd["m_prime"] - m) ** 2).mean())

    module = LitPolicy(model_config("tfa", masked_rec="target", loss_weights=weights), DATA_INFO)
    history = Losses()
    trainer(max_steps=40, callbacks=[history]).fit(module, DataLoader(with_mask(windows(32)), batch_size=8,
                                                                      shuffle=True))
    first, last = np.mean([h["where"] for h in history.history[:5]]), np.mean([h["where"] for h in history.history[-5:]])
    assert last < 0.5 * first, (first, last)
    # validation logs how far the read-out is from the mask centroid, in pixels, beside a fixed spot
    got = trainer().validate(module, DataLoader(with_mask(windows(8, seed=1)), batch_size=8), verbose=False)[0]
    assert 0 < got["val/where_px"] < got["val/where_px_mean"], got

    with pytest.raises(ValueError, match="use_masks"):
        LitPolicy(model_config("wo_tfa", loss_weights={**weights, "rec_masked": 1.0}), DATA_INFO)
    with pytest.raises(ValueError, match="masked_rec='pixels'"):
        LitPolicy(model_config("tfa", masked_rec="pixels"), DATA_INFO)
    with pytest.raises(KeyError, match="batch\\['mask'\\]"):
        LitPolicy(model_config("tfa", masked_rec="target"), DATA_INFO).inputs({k: v for k, v in batch.items() if k != "mask"})


def test_random_shift_moves_a_windows_frames_and_masks_together_in_training_only():
    """augment_shift: one random offset per window, the same for its frames, masked frames and mask, within
    the pad; validation and the agent (eval mode) see the frames as recorded."""
    from tfa_lightning.models.augment import random_shift

    frames = torch.zeros(3, T, 3, SIZE, SIZE)
    frames[:, :, :, 10, 12] = 1.0  # one bright pixel per frame
    mask = frames[:, :, 0].clone()
    shifted = random_shift([frames, frames * 0.5], 3, torch.Generator().manual_seed(1))[0]
    a, b, c = random_shift([frames, frames * 0.5, mask], 3, torch.Generator().manual_seed(1))
    assert torch.equal(a, shifted)  # the offsets come from the generator alone
    for i in range(3):
        where = a[i, 0, 0].nonzero().tolist()
        assert len(where) == 1 and abs(where[0][0] - 10) <= 3 and abs(where[0][1] - 12) <= 3
        assert all(a[i, t, 0].nonzero().tolist() == where for t in range(T))  # one offset per window
        assert b[i, 0, 0].nonzero().tolist() == where and c[i, 0].nonzero().tolist() == where
    offsets = {tuple(a[i, 0, 0].nonzero()[0].tolist()) for i in range(3)}
    assert len(offsets) > 1  # windows get their own offsets
    assert random_shift([frames], 0)[0] is frames
    with pytest.raises(ValueError, match="every tensor must be"):
        random_shift([frames, mask[:, :2]], 2)

    module = LitPolicy(model_config("tfa", augment_shift=3), DATA_INFO)
    batch = next(iter(DataLoader(windows(4), batch_size=4)))
    module.train()
    inp = module.inputs(batch)
    assert not torch.equal(inp["x"], batch["frames"].flatten(0, 1))
    module.eval()
    assert torch.equal(module.inputs(batch)["x"], batch["frames"].flatten(0, 1))


def _term_grads(module: LitPolicy, batch: dict[str, torch.Tensor], term: str) -> tuple[float, torch.Tensor, torch.Tensor]:
    """One term of L_G on ``batch`` (the same draws for every module: seed 1) and its gradients on E's and G's
    weights. ``term``: a key of generator_losses, "x" (||x' - x||^2 alone) or "full" (D's full head on x' alone)."""
    module.zero_grad()
    torch.manual_seed(1)
    inp = module.inputs(batch)
    fwd = module.visual_forward(inp)
    vis = inp["vis"]
    if term == "x":
        loss = F.mse_loss(fwd["x_prime"], vis["x"])
    elif term == "full":
        module.discriminator.requires_grad_(False)
        out = module.discriminator(fwd["x_prime"], "full")
        loss = F.cross_entropy(out.object_logits, vis["object"]) + F.cross_entropy(out.colour_logits, vis["colour"])
        module.discriminator.requires_grad_(True)
    else:
        loss = module.generator_losses(inp, fwd)[term]
    loss.backward()
    part = lambda m: torch.cat([p.grad.flatten() for p in m.parameters() if p.grad is not None])  # noqa: E731
    return float(loss.detach()), part(module.encoder), part(module.generator)


def _paper_and(**overrides) -> tuple[LitPolicy, LitPolicy]:
    """TFA as the paper trains it and a twin with ``overrides``, with the same weights, in training mode."""
    torch.manual_seed(0)
    paper = LitPolicy(model_config("tfa"), DATA_INFO).train()
    other = LitPolicy(model_config("tfa", **overrides), DATA_INFO).train()
    other.load_state_dict(paper.state_dict())
    return paper, other


def test_masked_detach_keeps_the_m_terms_out_of_e_and_gives_g_the_same_gradients():
    """masked_detach (beyond the paper): the losses are the same numbers, G's gradients are the same, and E's
    gradient from L_rec is only the x' term's, while by default the m term reaches E too."""
    paper, detach = _paper_and(masked_detach=True)
    batch = _batch()
    rec_p, e_p, g_p = _term_grads(paper, batch, "rec")
    rec_d, e_d, g_d = _term_grads(detach, batch, "rec")
    _, e_x, _ = _term_grads(detach, batch, "x")
    assert rec_d == pytest.approx(rec_p, rel=1e-6)
    torch.testing.assert_close(g_d, g_p)
    torch.testing.assert_close(e_d, e_x)  # E hears only ||x' - x||^2
    assert not torch.allclose(e_p, e_x)  # the paper's: the m term reaches E too
    # L_GD: D's full head still reaches E through x', the masked head does not
    _, e_gd_p, _ = _term_grads(paper, batch, "gd")
    _, e_gd_d, _ = _term_grads(detach, batch, "gd")
    assert e_gd_d.abs().sum() > 0 and not torch.allclose(e_gd_d, e_gd_p)


def test_masked_gd_encoder_lets_d_masked_head_train_e_as_the_paper_and_g_not_at_all():
    """masked_gd=encoder (beyond the paper): L_GD is the same number and reaches E exactly as in the paper's
    step (G's weights are the same, so is the gradient into z), but G's weights hear D's full head only."""
    paper, held = _paper_and(masked_gd="encoder")
    batch = _batch()
    gd_p, e_p, g_p = _term_grads(paper, batch, "gd")
    gd_h, e_h, g_h = _term_grads(held, batch, "gd")
    _, _, g_full = _term_grads(paper, batch, "full")
    assert gd_h == pytest.approx(gd_p, rel=1e-6)
    torch.testing.assert_close(e_h, e_p)  # E: the paper's gradient, masked head included
    torch.testing.assert_close(g_h, g_full)  # G: the full head's only
    assert not torch.allclose(g_p, g_full)  # the paper's: the masked head steers G too
    # L_rec's m term still trains G (and E), and no weight of G is left held after the step
    _, _, g_rec = _term_grads(held, batch, "rec")
    assert g_rec.abs().sum() > 0 and all(p.requires_grad for p in held.generator.parameters())
    with pytest.raises(ValueError, match="masked_gd='g'"):
        LitPolicy(model_config("tfa", masked_gd="g"), DATA_INFO)
