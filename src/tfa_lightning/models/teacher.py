"""The task-focused attention teacher (paper Section 3.1, supplementary table).

Command words -> embedding W_omega (d_v) -> LSTM (d_h) -> u, its last hidden
state. Frame -> backbone -> phi [k, d_phi]. Then

    psi = tanh(phi W_f + u W_u)          [k, d_psi]   (u repeated over the k regions)
    p   = softmax(psi W_p)               [k]          attention over regions
    pooled = sum_i p_i phi_i             [d_phi]
    words  = sigmoid(tau(pooled))        [|V|]        tau an MLP, VOCAB order (= ``bow``)

trained with a multi-label cross-entropy against the command's bag of words:
the only way to name the command's words from one pooled feature is to attend
to the commanded object. No pixel labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn.utils.rnn import pack_padded_sequence

from tfa_lightning.models.backbones import build_backbone

PAD = 0  # token id 0 pads a command (the token contract of core.commands, which models do not import)


@dataclass
class TeacherOutput:
    p: Tensor  # [B, k] attention probabilities over the regions (rows sum to 1)
    grid: tuple[int, int]  # (h, w) with h * w = k, row-major like p
    word_logits: Tensor  # [B, |V|] pre-sigmoid word scores, VOCAB order


class Teacher(nn.Module):
    def __init__(self, vocab_size: int, backbone: nn.Module, d_phi: int, d_v: int = 200, d_h: int = 200,
                 d_psi: int = 200, d_tau: int = 200, detector: bool = False,
                 query_tokens: tuple[int, ...] | None = None) -> None:
        super().__init__()
        self.backbone = backbone
        # Beyond the paper: the token ids the query reads (None: the whole sentence, the paper). Only the
        # colour and object words: "pick up the white plate" and "push the white plate ..." ask the same
        # query. Derived from the config, so not saved in checkpoints (persistent=False).
        keep = None
        if query_tokens is not None:
            keep = torch.zeros(vocab_size + 1, dtype=torch.bool)
            keep[list(query_tokens)] = True
        self.register_buffer("query_keep", keep, persistent=False)  # None: every word (the paper)
        self.W_omega = nn.Embedding(vocab_size + 1, d_v, padding_idx=PAD)  # token id 0 = padding
        self.lstm = nn.LSTM(d_v, d_h, batch_first=True)
        self.W_f = nn.Linear(d_phi, d_psi)
        self.W_u = nn.Linear(d_h, d_psi, bias=False)
        self.W_p = nn.Linear(d_psi, 1, bias=False)  # a bias would cancel in the softmax
        self.tau = nn.Sequential(nn.Linear(d_phi, d_tau), nn.ReLU(inplace=True), nn.Linear(d_tau, vocab_size))
        # Beyond the paper: the words each region says on its own (trained from scene-level labels by
        # the teacher's multiple-instance term), its own head (mil_head=own) or tau itself (shared).
        self.detector = (nn.Sequential(nn.Linear(d_phi, d_tau), nn.ReLU(inplace=True), nn.Linear(d_tau, vocab_size))
                         if detector else None)

    def query_words(self, tokens: Tensor) -> Tensor:
        """The tokens the query reads (``query_tokens``; all of them for the paper's sentence query), in
        their order, padding last: two commands whose query words are equal ask the same query."""
        if self.query_keep is None:
            return tokens
        keep = self.query_keep[tokens]
        order = torch.argsort((~keep).to(torch.int8), dim=-1, stable=True)
        return torch.where(keep, tokens, PAD).gather(-1, order)

    def encode_command(self, tokens: Tensor) -> Tensor:
        """u: the LSTM's hidden state after each command's last (non-padding) word it reads (``query_tokens``)."""
        tokens = self.query_words(tokens)
        lengths = (tokens != PAD).sum(1)
        if bool((lengths == 0).any()):
            raise ValueError("a command has no tokens (all padding); tokens must come from commands.tokenize")
        packed = pack_padded_sequence(self.W_omega(tokens), lengths.cpu(), batch_first=True, enforce_sorted=False)
        _, (h, _) = self.lstm(packed)
        return h[-1]

    def forward(self, frame: Tensor, tokens: Tensor) -> TeacherOutput:
        phi, grid = self.backbone(frame)  # [B, k, d_phi]
        return self.attend(phi, grid, tokens)

    def attend(self, phi: Tensor, grid: tuple[int, int], tokens: Tensor) -> TeacherOutput:
        """Attention and words for visual features ``phi`` [B, k, d_phi] and commands ``tokens`` [B, L],
        or several commands per frame [B, Q, L] (outputs then [B, Q, ...]; W_f(phi) is shared).

        With several, a frame's queries that read the same words (the content query's "pick up" and "push
        the white plate"; a command asked twice) are attended once and the result shared: psi [B, Q, k, d_psi]
        is most of a teacher step's time. The outputs, and so the gradients, are the same as without."""
        if tokens.dim() == 2:
            out = self.attend(phi, grid, tokens[:, None])
            return TeacherOutput(p=out.p[:, 0], grid=grid, word_logits=out.word_logits[:, 0])
        pick, back = distinct_queries(self.query_words(tokens))
        tokens = tokens.gather(1, pick[..., None].expand(-1, -1, tokens.shape[-1]))  # [B, U, L]
        u = self.encode_command(tokens.flatten(0, 1)).view(len(phi), tokens.shape[1], -1)  # [B, U, d_h]
        psi = torch.tanh(self.W_f(phi).unsqueeze(1) + self.W_u(u).unsqueeze(2))  # [B, U, k, d_psi]
        p = torch.softmax(self.W_p(psi).squeeze(-1), dim=-1)  # [B, U, k]
        words = self.tau(torch.einsum("bqk,bkd->bqd", p, phi))
        return TeacherOutput(p=p.gather(1, back[..., None].expand(-1, -1, p.shape[-1])), grid=grid,
                             word_logits=words.gather(1, back[..., None].expand(-1, -1, words.shape[-1])))


def distinct_queries(words: Tensor) -> tuple[Tensor, Tensor]:
    """For query words [B, Q, L]: ``pick`` [B, U], the positions of each frame's distinct queries (first
    occurrences, in order; frames with fewer than U repeat one), and ``back`` [B, Q], each query's index
    among them, so ``distinct.gather(1, back)`` restores the Q queries."""
    same = (words[:, :, None] == words[:, None]).all(-1)  # [B, Q, Q]
    first = same.to(torch.int8).argmax(-1)  # [B, Q]: the first query asking the same words
    distinct = first == torch.arange(words.shape[1], device=words.device)
    rank = distinct.long().cumsum(1) - 1
    pick = torch.argsort((~distinct).to(torch.int8), dim=1, stable=True)[:, : int(distinct.sum(1).max())]
    return pick, rank.gather(1, first)


def build_teacher(model: dict, vocab_size: int, pretrained: bool = True,
                  content_tokens: tuple[int, ...] | None = None) -> Teacher:
    """The teacher of a model config (conf/model/teacher.yaml); ``pretrained=False`` skips backbone weight files.
    ``content_tokens``: the colour and object words' token ids, which ``model.query=content`` reads alone."""
    query = model.get("query", "sentence")
    if query not in ("sentence", "content"):
        raise ValueError(f"model.query={query!r} (conf/model/teacher.yaml): use sentence or content")
    if query == "content" and not content_tokens:
        raise ValueError("model.query=content needs the content words' token ids (content_tokens)")
    backbone = build_backbone(model, pretrained=pretrained)
    return Teacher(vocab_size, backbone, d_phi=backbone.d_phi, d_v=int(model.get("d_v", 200)),
                   d_h=int(model.get("d_h", 200)), d_psi=int(model.get("d_psi", 200)),
                   d_tau=int(model.get("d_tau", 200)), query_tokens=content_tokens if query == "content" else None,
                   detector=model.get("mil_head", "own") == "own"
                   and (float(model.get("mil_weight", 0.0)) > 0 or float(model.get("follow_weight", 0.0)) > 0))
