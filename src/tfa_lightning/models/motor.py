"""Motor network: z sequence -> MDN over the next joint targets (paper Sec. 3.2, supplementary figure).

Dropout 0.5 on z, then 3 stacked LSTMs with skip connections (Graves 2013):
layer 1 sees the input, layer l > 1 sees the input and layer l-1's output;
each layer's output is layer-normalised; all normalised outputs, concatenated,
feed the mixture density head. Layer norm sits between the LSTMs (not inside
the cell) so each layer stays a fused ``nn.LSTM``.

The input may also carry the normalised joint state at the frame
(``state_dim=8``, the ``use_state`` option; the paper's policy sees only image
and command). ``step`` runs one frame with a carried state, exactly as
``forward`` runs a whole window (tested).
"""

from __future__ import annotations

import torch
from torch import nn

from tfa_lightning.models.mdn import MDNParams, MixtureDensityHead

LSTMState = tuple[tuple[torch.Tensor, torch.Tensor], ...]  # (h, c) per layer, each [1, B, hidden]


class MotorNetwork(nn.Module):
    def __init__(
        self,
        z_dim: int,
        hidden: int,
        n_components: int,
        out_dim: int = 8,
        state_dim: int = 0,
        n_layers: int = 3,
        z_dropout: float = 0.5,
        sigma_min: float = 1e-3,
    ) -> None:
        super().__init__()
        self.state_dim = state_dim
        in_dim = z_dim + state_dim
        self.dropout = nn.Dropout(z_dropout)
        self.lstms = nn.ModuleList(
            nn.LSTM(in_dim + (hidden if i else 0), hidden, batch_first=True) for i in range(n_layers)
        )
        self.norms = nn.ModuleList(nn.LayerNorm(hidden) for _ in range(n_layers))
        self.mdn = MixtureDensityHead(n_layers * hidden, out_dim, n_components, sigma_min)

    def forward(
        self, z_seq: torch.Tensor, state: LSTMState | None = None, joint_state: torch.Tensor | None = None
    ) -> tuple[MDNParams, LSTMState]:
        """z_seq [B, T, d_z] (joint_state [B, T, 8] with use_state) -> (MDN params [B, T, ...], state)."""
        inputs = self.dropout(z_seq)
        if self.state_dim:
            if joint_state is None:
                raise ValueError("this motor network was built with use_state=true: pass joint_state [B, T, 8]")
            inputs = torch.cat([inputs, joint_state], dim=-1)
        outputs, new_state = [], []
        below: torch.Tensor | None = None
        for i, (lstm, norm) in enumerate(zip(self.lstms, self.norms)):
            x = inputs if below is None else torch.cat([inputs, below], dim=-1)
            h, hc = lstm(x, None if state is None else state[i])
            below = norm(h)
            outputs.append(below)
            new_state.append(hc)
        return self.mdn(torch.cat(outputs, dim=-1)), tuple(new_state)

    def step(
        self, z: torch.Tensor, state: LSTMState | None = None, joint_state: torch.Tensor | None = None
    ) -> tuple[MDNParams, LSTMState]:
        """One frame: z [B, d_z] (joint_state [B, 8]) -> (MDN params [B, ...], state)."""
        params, state = self.forward(
            z.unsqueeze(1), state, None if joint_state is None else joint_state.unsqueeze(1)
        )
        return MDNParams(*(p.squeeze(1) for p in params)), state
