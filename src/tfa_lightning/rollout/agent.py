"""A trained LitPolicy behind the rollout interface (``reset(command)``, ``act(frame)``), and the
plain, picklable spec a rollout worker rebuilds it from."""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import cv2
import numpy as np
import torch

from tfa_lightning.core.commands import Command
from tfa_lightning.core.images import uint8_to_unit, unit_to_uint8
from tfa_lightning.lit.policy import LitPolicy
from tfa_lightning.models.mdn import MDNParams, check_action
from tfa_lightning.models.motor import LSTMState


class PolicyAgent:
    """A trained LitPolicy behind the rollout interface: ``reset(command)``, ``act(frame) -> float32[8]``.

    The module is put in eval mode. With ``context`` = the training window length (the
    model's ``agent_context``), the motor network re-reads the last ``context`` latents
    from a zero LSTM state at every step, exactly what it saw in training (windows that
    start from a zero state); with ``context=None`` the LSTM state is carried from frame
    to frame for the whole episode. ``reset`` clears either. The
    action is read from the MDN by ``action`` (``models.mdn.ACTIONS``: ``mode``, the most probable
    component's mean; ``peak``, the component mean of highest mixture density; ``sample``, a draw;
    default: the model's ``action``), denormalised to joint angles (rad) and gripper opening. With ``keep_reconstructions`` the
    last (x', m') is kept as uint8 images in ``last_reconstruction`` (m' is
    None for models without the masked branch). With ``use_state`` models,
    and models trained on delta targets (``data.targets=delta``: the action is the
    measured joints plus the predicted delta), ``act`` needs ``state=`` (the measured
    joints, ``info["state"]``). A blind
    policy (``model.blind``) gets a constant instead of the command
    (``LitPolicy.command_input``): its actions do not depend on ``reset``'s command. ``floor``, a callable
    on the 8-vector (``sim.guard.TableFloor``), post-processes every action (beyond the paper; off by default).
    """

    def __init__(self, module: LitPolicy, action: str | None = None, keep_reconstructions: bool = False,
                 floor: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.module = module.eval()
        self.floor = floor
        self.action = check_action(module.cfg["action"] if action is None else action, key="action")
        self.keep_reconstructions = keep_reconstructions
        self.needs_state = bool(module.cfg["use_state"]) or module.delta_targets
        self.device = next(module.parameters()).device
        self.context = module.cfg.get("agent_context")
        self.state: LSTMState | None = None
        self.history: list[tuple[torch.Tensor, torch.Tensor | None]] = []  # (z, joints) of the last frames
        self.bow: torch.Tensor | None = None
        self.last_reconstruction: tuple[np.ndarray, np.ndarray | None] | None = None

    def reset(self, command: Command) -> None:
        self.state = None
        self.history = []
        self.last_reconstruction = None
        self.bow = self.module.command_input(torch.from_numpy(command.bag_of_words()).to(self.device)[None])

    @torch.no_grad()
    def act(self, frame: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        if self.bow is None:
            raise RuntimeError("PolicyAgent.act before reset(command): the command is unknown")
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"PolicyAgent.act needs an RGB frame uint8 HxWx3, got {frame.dtype} {frame.shape}")
        size = self.module.image_size
        if frame.shape[:2] != (size, size):
            frame = cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)
        x = uint8_to_unit(torch.from_numpy(frame).to(self.device))[None]
        m = self.module
        mu, _ = m.encoder(x, self.bow)
        joints = None
        if self.needs_state:
            if state is None:
                raise ValueError("this policy was trained with use_state=true or data.targets=delta: "
                                 "call act(frame, state=info['state'])")
            measured = torch.as_tensor(state, dtype=torch.float32, device=self.device)[None]
            if m.cfg["use_state"]:
                joints = m.normalise(measured)
        if self.context:
            self.history = [*self.history[-(int(self.context) - 1):], (mu, joints)]
            z_seq = torch.stack([z for z, _ in self.history], dim=1)
            j_seq = torch.stack([j for _, j in self.history], dim=1) if joints is not None else None
            seq, _ = m.motor(z_seq, None, j_seq)
            params = MDNParams(*(p[:, -1] for p in seq))
        else:
            params, self.state = m.motor.step(mu, self.state, joints)
        action = params.action(self.action)
        if self.keep_reconstructions:
            if m.generator is None:
                raise ValueError(f"model {m.cfg['name']} has no generator: it cannot keep reconstructions")
            x_prime, m_prime = m.generator(mu, self.bow)
            self.last_reconstruction = (unit_to_uint8(x_prime[0]), None if m_prime is None else unit_to_uint8(m_prime[0]))
        action = m.denormalise_target(action)
        if m.delta_targets:
            action = action + measured
        action = action[0].cpu().numpy().astype(np.float32)
        return action if self.floor is None else self.floor(action)


def agent_spec(module: LitPolicy, action: str | None = None) -> dict[str, Any]:
    """Plain hyper-parameters + a CPU state dict: picklable, so a rollout worker can rebuild the agent."""
    return {
        "hparams": copy.deepcopy(dict(module.hparams)),
        "state_dict": {k: v.detach().cpu().clone() for k, v in module.state_dict().items()},
        "action": action,
    }


def agent_from_spec(spec: Mapping[str, Any], keep_reconstructions: bool = False, floor=None) -> PolicyAgent:
    """The PolicyAgent that ``agent_spec`` described, on CPU."""
    module = LitPolicy(**spec["hparams"])
    module.load_state_dict(spec["state_dict"])
    return PolicyAgent(module, action=spec["action"], keep_reconstructions=keep_reconstructions, floor=floor)

