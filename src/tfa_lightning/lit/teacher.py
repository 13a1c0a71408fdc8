"""Training the attention teacher: multi-label cross-entropy against the command's bag of words.

The paper's loss alone lets the teacher cheat ("attention as a code"): it can look at
the robot arm, which is in every frame, at a spot chosen by the command, and decode the
words from that spot. Two terms (weights in conf/model/teacher.yaml; 0 = the paper's
loss alone) leave looking at the named object as the only way to a low loss:

- ``absent_weight``: each frame is also asked for every command of the dataset whose
  object is not in its scene (episode meta: scene-level labels, never pixels); those
  commands' object and colour words must then stay silent
  (:func:`tfa_lightning.core.commands.absent_target`). A code that names the words from
  the arm names them in these scenes too, and pays.
- ``entropy_weight``: a penalty on the entropy of p. A peaked attention cannot spell
  the words with a mixture of unrelated regions (the second kind of code seen).
- ``present_weight``: each frame is also asked for every command of the dataset whose
  object *is* in its scene (the rivals of the commanded object): four queries a frame on
  push instead of one.
- ``mil_weight``: a region word detector (its own head, or tau: ``mil_head``) trained by
  multiple-instance learning from the same scene-level labels: some region says each
  colour and object word of the scene's objects, none says the others. It shapes the
  region features phi, and with it the teacher found the red bowl, which the terms above
  left at 0.000 (docs/results/session5-teacher/). ``mil_background_weight``: most regions say no
  colour or object word (the mean over regions of BCE toward 0): a word painted over the whole table,
  which the smooth max rewards (task=all seed 0's "box" said by the background of scenes with a box,
  never by the blue box), pays per region, and one peaked region barely. ``mil_background_start`` and
  ``_stop``: the epochs it is on, [start, stop): task=all's blue box is won or lost in epoch 0, its white
  objects, which the term slows, are found in epoch 1 without it.
- ``agree_weight``: queries that name the same object with another verb (task=all asks both
  "pick up the white plate" and "push the white plate ...") attend alike on the same frame: KL to
  their mean map. Task=all's pick-plate query looked at the table where its push twin found the
  plate (docs/results/session18-teacher/query_swap.md). Push or pick alone has no such pairs.
- ``query``: ``sentence`` (the paper: the LSTM reads the whole command) or ``content``: it reads the
  colour and object words alone, so commands that name one object with another verb share their
  query (beyond the paper; see ``agree_weight`` for the loss-side attempt, which failed).
- ``queries_per_step``: ask a random k of those N queries each step (null: all N). The loss
  terms are weighted means, so this estimates the same terms at k / N of the cost.
- ``warmup_epochs``: the entropy penalty (and ``follow_weight``) start after this many
  epochs, so the map is not sharpened onto the first spot found before every region earned
  gradient. ``follow_weight``: KL from p to the detector's regions (off: it halved p on
  target, the detector fires on a halo around the objects). ``follow_gate=unnamed`` weighs it per query by
  1 - how surely the query names its least sure content word: a query locked on a spot that names nothing
  (task=all: the dumbbell and the blue ring on the gripper at seed 1, while the detector had them) is pulled
  to the detector's regions, and a query that found its object keeps its peak. ``follow_floor`` (gate
  unnamed): every query follows at least this much, so a found peak on the object's rim (task=all's red bowl)
  is still pulled to the detector's whole blob.

All weights 0 is the paper's loss.

Validation measures what the attention is for (``tfa_lightning.report.attention``):
attention on the target's pixels against a uniform map, word retrieval, and a
Fig. 3-like picture (frames, masked frames, top words) written to the run folder
and to the logger when it takes images.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import lightning.pytorch as L
import torch
import torch.nn.functional as F
from torch import Tensor

from tfa_lightning.core.checkpoints import read_checkpoint
from tfa_lightning.core.commands import COMMANDS, CONTENT_INDEX, VOCAB
from tfa_lightning.lit.teacher_figure import plot_attention_examples, top_words
from tfa_lightning.models.attention_metrics import attention_on_target, uniform_on_target, word_retrieval
from tfa_lightning.models.mask import apply_mask, teacher_mask
from tfa_lightning.models.teacher import TeacherOutput, build_teacher

QUERY_KEYS = ("neg_tokens", "neg_target", "neg_weight", "pos_target", "pos_weight")  # [B, N, ...]: one row per query
FOLLOW_GATES = ("none", "unnamed")  # model.follow_gate
N_EXAMPLES = 8  # frames shown in the validation figure, from distinct episodes


class LitTeacher(L.LightningModule):
    """``model``: conf/model/teacher.yaml as a plain dict; ``data_info``: ``EpisodeDataModule.data_info``.

    ``pretrained=False`` builds the backbone without reading its weight file
    (a checkpoint supplies the weights; see :func:`load_teacher`).
    """

    def __init__(self, model: dict, data_info: dict, pretrained: bool = True) -> None:
        super().__init__()
        self.save_hyperparameters("model", "data_info")
        vocab_size = int(data_info["vocab_size"])
        if vocab_size != len(VOCAB):
            raise ValueError(f"data_info.vocab_size={vocab_size} but the vocabulary has {len(VOCAB)} words; "
                             "the dataset was made with another vocabulary: collect it again")
        if model.get("scheduler", "none") not in ("none", "cosine"):
            raise ValueError(f"model.scheduler={model['scheduler']!r} (conf/model/teacher.yaml): use none or cosine")
        if model.get("follow_gate", "none") not in FOLLOW_GATES:
            raise ValueError(f"model.follow_gate={model['follow_gate']!r} (conf/model/teacher.yaml): use one of "
                             f"{', '.join(FOLLOW_GATES)}")
        if not 0.0 <= float(model.get("follow_floor", 0.0)) <= 1.0:
            raise ValueError(f"model.follow_floor={model['follow_floor']!r} (conf/model/teacher.yaml): the least "
                             "weight of a query's follow term under the gate, use a number in [0, 1]")
        start, stop = model.get("mil_background_start", 0), model.get("mil_background_stop")
        def epoch(v: Any) -> bool:
            return isinstance(v, int) and not isinstance(v, bool)
        if not (epoch(start) and start >= 0):
            raise ValueError(f"model.mil_background_start={start!r} (conf/model/teacher.yaml): the epoch the "
                             "background term starts at, use an integer >= 0")
        if stop is not None and not (epoch(stop) and stop > start):
            raise ValueError(f"model.mil_background_stop={stop!r} (conf/model/teacher.yaml): the epoch the "
                             f"background term stops at, use null (never) or an integer > mil_background_start={start}")
        self.net = build_teacher(model, vocab_size, pretrained=pretrained,
                                 content_tokens=tuple(i + 1 for i in CONTENT_INDEX))  # token id = VOCAB index + 1
        self.mask_options: dict[str, Any] = dict(model.get("mask") or {})
        self._sums: dict[str, list[float]] = {}  # metric -> [sum, count] over the validation epoch
        self._examples: list[dict[str, Tensor]] = []
        self._content = torch.zeros(vocab_size)  # 1 on the colour and object words
        self._content[list(CONTENT_INDEX)] = 1.0

    def forward(self, frame: Tensor, tokens: Tensor) -> TeacherOutput:
        return self.net(frame, tokens)

    def mask(self, frame: Tensor, tokens: Tensor, out: TeacherOutput | None = None) -> Tensor:
        """The teacher's mask [B, H, W] in [0, 1] for frames [B, 3, H, W]; m = frame * mask."""
        out = out if out is not None else self.net(frame, tokens)
        return teacher_mask(out.p, out.grid, tuple(frame.shape[-2:]), **self.mask_options)

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        n = len(batch["frame"])
        phi, grid = self.net.backbone(batch["frame"])
        weight = float(self.hparams["model"].get("absent_weight", 0.0))
        present_weight = float(self.hparams["model"].get("present_weight", 0.0))
        queries = weight > 0 or present_weight > 0
        if queries:
            # The same frames asked for every command of the dataset: objects that are not there
            # must stay silent, objects that are (the commanded one and its rivals) must be named.
            k = self.hparams["model"].get("queries_per_step")
            if k and batch["neg_tokens"].shape[1] > int(k):
                # A random k of the N queries this step (the same for the whole batch): each costs a pass of
                # the attention over every region, and task=all has 10, so all of them would take 2.5x push's time
                pick = torch.randperm(batch["neg_tokens"].shape[1], device=phi.device)[: int(k)]
                batch = {**batch, **{key: batch[key][:, pick] for key in QUERY_KEYS}}
            # The command and the N queries in one attention pass: the command is one of them, and the
            # pass attends each distinct query of a frame once (models.teacher.Teacher.attend)
            both = self.net.attend(phi, grid, torch.cat([batch["tokens"][:, None], batch["neg_tokens"]], 1))
            out = TeacherOutput(p=both.p[:, 0], grid=grid, word_logits=both.word_logits[:, 0])
            neg = TeacherOutput(p=both.p[:, 1:], grid=grid, word_logits=both.word_logits[:, 1:])  # [B, N, ...]
        else:
            out, neg = self.net.attend(phi, grid, batch["tokens"]), None
        loss = F.binary_cross_entropy_with_logits(out.word_logits, batch["bow"])  # the paper's loss
        self.log("train/loss_words", loss, batch_size=n)
        if queries:
            for name, w_term, target, w in (("absent", weight, batch["neg_target"], batch["neg_weight"]),
                                            ("present", present_weight, batch.get("pos_target"), batch.get("pos_weight"))):
                if w_term > 0:
                    term = (F.binary_cross_entropy_with_logits(neg.word_logits, target, reduction="none")
                            * w).sum() / w.sum().clamp_min(1.0)
                    self.log(f"train/loss_{name}", term, batch_size=n)
                    loss = loss + w_term * term
        agree_weight = float(self.hparams["model"].get("agree_weight", 0.0))
        if agree_weight > 0 and neg is not None:
            agree = self._agreement(neg.p, batch["pos_target"], batch["pos_weight"][..., 0])
            self.log("train/loss_agree", agree, batch_size=n)
            loss = loss + agree_weight * agree
        entropy_weight = float(self.hparams["model"].get("entropy_weight", 0.0))
        warm = self.current_epoch < int(self.hparams["model"].get("warmup_epochs", 0))
        if warm:  # a diffuse map and a detector first: every region earns gradient before the map is sharpened
            entropy_weight = 0.0
        if entropy_weight > 0:
            # A peaked attention cannot spell the words with a mixture of unrelated regions (a code).
            entropy = -(out.p * out.p.clamp_min(1e-12).log()).sum(1).mean()
            self.log("train/attention_entropy", entropy, batch_size=n)
            loss = loss + entropy_weight * entropy
        m = self.hparams["model"]
        mil_weight, follow_weight = float(m.get("mil_weight", 0.0)), float(m.get("follow_weight", 0.0)) * (not warm)
        if mil_weight > 0 or follow_weight > 0:
            # [B, k, |V|]: the words each region says on its own; with tau itself (mil_head=shared) a region
            # that says words its scene's objects do not (a fixed "code" spot on the table) pays for it
            r = (self.net.detector or self.net.tau)(phi)
            if mil_weight > 0:
                # Multiple-instance learning from scene-level labels: some region says each word of
                # the scene's objects (a smooth max over regions), no region says the others.
                s = float(m.get("mil_sharpness", 5.0))
                bag = (torch.logsumexp(s * r, dim=1) - math.log(r.shape[1])) / s
                w = batch["scene_words_weight"]
                if m.get("mil_balance", False):  # a word most scenes say ("white") learns from its few negatives too
                    w = self._balanced(batch["scene_words"], w)
                mil = (F.binary_cross_entropy_with_logits(bag, batch["scene_words"], reduction="none") * w).sum() \
                    / w.sum().clamp_min(1.0)
                self.log("train/loss_mil", mil, batch_size=n)
                loss = loss + mil_weight * mil
                background_weight = float(m.get("mil_background_weight", 0.0))
                stop = m.get("mil_background_stop")
                if background_weight > 0 and m.get("mil_background_start", 0) <= self.current_epoch \
                        and (stop is None or self.current_epoch < stop):  # on for epochs [start, stop)
                    content = self._content.to(r)
                    background = (F.softplus(r) * content).sum(-1).mean() / content.sum()
                    self.log("train/loss_mil_background", background, batch_size=n)
                    loss = loss + mil_weight * background_weight * background
            if follow_weight > 0:
                # The attention follows the detector: to the regions that say all the query's content
                # words. Its gradient (p - q) reaches every region, also those p has left: no lock-in.
                p, bow, keep = out.p[:, None], batch["bow"][:, None], torch.ones(n, 1, device=phi.device)
                logits = out.word_logits[:, None]
                if neg is not None and "pos_weight" in batch:  # the scene's other objects too
                    p, bow = torch.cat([p, neg.p], 1), torch.cat([bow, batch["pos_target"]], 1)
                    keep = torch.cat([keep, batch["pos_weight"][..., 0]], 1)
                    logits = torch.cat([logits, neg.word_logits], 1)
                weight = keep
                if m.get("follow_gate", "none") == "unnamed":  # only queries that do not yet name their object
                    # still a mean over all queries: ~follow_floor once all are found
                    weight = keep * self._unnamed(logits, bow).clamp_min(float(m.get("follow_floor", 0.0)))
                follow = (self._follow(p, bow, r, float(m.get("follow_temperature", 1.0))) * weight).sum() \
                    / keep.sum().clamp_min(1.0)
                self.log("train/loss_follow", follow, batch_size=n)
                loss = loss + follow_weight * follow
        self.log("train/loss", loss, prog_bar=True, batch_size=n)
        return loss

    def _agreement(self, p: Tensor, bow: Tensor, here: Tensor) -> Tensor:
        """Mean KL(q || p_i) over the present queries i [B, N] that share their colour and object words with
        another present query ("pick up the white plate", "push the white plate from left to right"), where
        q is the mean map of that group, its gradient stopped: one object, one place, whatever the verb.
        Label-free: which commands name the same object is in the words; 0 where no two queries do."""
        content = bow[0] * self._content.to(bow)  # [N, |V|]: the same rows in every frame (the dataset's queries)
        same = (content[:, None] == content[None]).all(-1).to(p)  # [N, N]
        w = same[None] * here[:, None, :]  # [B, N, N]: query j present and naming i's object
        count = w.sum(-1)
        q = (torch.einsum("bij,bjk->bik", w, p) / count.clamp_min(1.0)[..., None]).detach()
        keep = here * (count > 1)
        kl = (q * (q.clamp_min(1e-12).log() - p.clamp_min(1e-12).log())).sum(-1)
        return (kl * keep).sum() / keep.sum().clamp_min(1.0)

    @staticmethod
    def _balanced(target: Tensor, weight: Tensor) -> Tensor:
        """MIL weights [B, |V|] for scene words ``target`` [B, |V|] in which, per word, the batch's scenes that
        say it and those that do not weigh half each (same total): "white" (plate, towel, QR box) is said by 86% of
        task=all's scenes, so unbalanced, the white gripper answers it and its few negatives barely count.
        A word that only one side of the batch has keeps its weights."""
        pos, neg = (weight * target).sum(0), (weight * (1 - target)).sum(0)
        both = (pos > 0) & (neg > 0)
        half = 0.5 * (pos + neg)
        scale = torch.where(target > 0, half / pos.clamp_min(1e-12), half / neg.clamp_min(1e-12))
        return weight * torch.where(both, scale, torch.ones_like(scale))

    def _unnamed(self, word_logits: Tensor, bow: Tensor) -> Tensor:
        """1 - how surely a query [B, Q] names its least sure colour or object word (gradient stopped): ~0 for a
        query that found its object, ~1 for one stuck on a spot that says none of them (the gripper)."""
        content = bow * self._content.to(bow)
        sure = torch.where(content > 0, torch.sigmoid(word_logits), torch.ones_like(word_logits)).amin(-1)
        return (1.0 - sure).detach()

    def _follow(self, p: Tensor, bow: Tensor, r: Tensor, temperature: float) -> Tensor:
        """KL(q || p) [B, Q] for attention p [B, Q, k] and queries' words ``bow`` [B, Q, |V|], where q is
        the softmax over regions of how surely each region's own words ``r`` [B, k, |V|] are the
        query's colour and object words (a red distractor says "red" but not "bowl")."""
        q = self._follow_target(bow, r, temperature).detach()
        return (q * (q.clamp_min(1e-12).log() - p.clamp_min(1e-12).log())).sum(-1)

    def _follow_target(self, bow: Tensor, r: Tensor, temperature: float) -> Tensor:
        """q [B, Q, k]: the softmax over regions of how surely each region's words ``r`` [B, k, |V|] are the
        colour and object words of the queries ``bow`` [B, Q, |V|]."""
        content = bow * self._content.to(bow)
        score = torch.einsum("bkv,bqv->bqk", F.logsigmoid(r), content)
        return torch.softmax(score / temperature, dim=-1)

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        phi, grid = self.net.backbone(batch["frame"])
        out = self.net.attend(phi, grid, batch["tokens"])
        n = len(batch["frame"])
        self.log("val/loss", F.binary_cross_entropy_with_logits(out.word_logits, batch["bow"]), batch_size=n,
                 prog_bar=True)
        self._accumulate_per_command("val/attention_on_target", attention_on_target(out.p, out.grid, batch["target_mask"]),
                                     batch["command"])
        if self.net.detector is not None:  # where the follow term would pull this command's attention
            q = self._follow_target(batch["bow"][:, None], self.net.detector(phi),
                                    float(self.hparams["model"].get("follow_temperature", 1.0)))[:, 0]
            # the follow term is only as right as this
            self._accumulate_per_command("val/detector_on_target", attention_on_target(q, grid, batch["target_mask"]),
                                         batch["command"])
        self._accumulate("val/attention_uniform", uniform_on_target(batch["target_mask"]))
        self._accumulate("val/attention_on_lookalike", attention_on_target(out.p, out.grid, batch["lookalike_mask"]))
        self._accumulate("val/word_retrieval", word_retrieval(out.word_logits, batch["bow"], CONTENT_INDEX).float())
        self._keep_examples(batch)

    def _accumulate_per_command(self, name: str, values: Tensor, command: Tensor) -> None:
        """``name`` over all frames and ``name/<command>`` per command: a mean can hide one never found."""
        self._accumulate(name, values)
        for c in command.unique().tolist():
            self._accumulate(f"{name}/{COMMANDS[c].name}", values[command == c])

    def _accumulate(self, name: str, values: Tensor) -> None:
        """Frame averages; NaN (target not visible) frames are left out."""
        values = values[~values.isnan()]
        acc = self._sums.setdefault(name, [0.0, 0.0])
        acc[0] += float(values.sum())
        acc[1] += len(values)

    def _keep_examples(self, batch: dict[str, Tensor]) -> None:
        """Up to N_EXAMPLES frames per command, each from its own episode; the figure takes them
        round-robin over commands, so every command is shown (Fig. 3: one example per command)."""
        seen = {int(e["episode"]) for e in self._examples}
        count: dict[int, int] = {}
        for e in self._examples:
            count[int(e["command"])] = count.get(int(e["command"]), 0) + 1
        for i, (ep, c) in enumerate(zip(batch["episode"].tolist(), batch["command"].tolist())):
            if count.get(c, 0) < N_EXAMPLES and ep not in seen:
                seen.add(ep)
                count[c] = count.get(c, 0) + 1
                self._examples.append({k: batch[k][i].detach() for k in ("frame", "tokens", "episode", "command")})

    def _shown(self) -> list[dict[str, Tensor]]:
        by_command: dict[int, list[dict[str, Tensor]]] = {}
        for e in self._examples:
            by_command.setdefault(int(e["command"]), []).append(e)
        queues = [by_command[c] for c in sorted(by_command)]
        shown = []
        while len(shown) < N_EXAMPLES and any(queues):
            shown += [q.pop(0) for q in queues if q][: N_EXAMPLES - len(shown)]
        return shown

    def on_validation_epoch_end(self) -> None:
        per_command = []
        for name, (total, count) in self._sums.items():
            value = total / count if count else float("nan")
            if name.startswith("val/attention_on_target/"):
                per_command += [value] if value == value else []  # NaN: never visible in these frames
                self.log(name, value)
            else:
                self.log(name, value, prog_bar=name != "val/attention_uniform")
        if per_command:  # the bar: every command found, not the mean
            self.log("val/attention_on_target_min", min(per_command), prog_bar=True)
        self._sums = {}
        if self._examples and not self.trainer.sanity_checking:
            self.log_figure(Path(self.trainer.default_root_dir) / "figures"
                            / f"teacher_attention_epoch{self.current_epoch:03d}.png")
        self._examples = []

    @torch.no_grad()
    def log_figure(self, path: Path) -> Path:
        """The Fig. 3-like picture of the kept validation examples, as PNG and to image-capable loggers."""
        shown = self._shown()
        frame = torch.stack([e["frame"] for e in shown])
        tokens = torch.stack([e["tokens"] for e in shown])
        out = self.net(frame, tokens)
        sentences = [" ".join(VOCAB[t - 1] for t in row if t) for row in tokens.tolist()]
        path = plot_attention_examples(frame, apply_mask(frame, self.mask(frame, tokens, out)), sentences,
                                       top_words(out.word_logits), path)
        for logger in self.loggers:
            if hasattr(logger, "log_image"):
                logger.log_image(key="val/attention_examples", images=[str(path)], step=self.global_step)
        return path

    def configure_optimizers(self):
        m = self.hparams["model"]
        params = [p for p in self.parameters() if p.requires_grad]
        opt = torch.optim.Adam(params, lr=float(m.get("lr", 1e-3)), weight_decay=float(m.get("weight_decay", 0.0)))
        if m.get("scheduler", "none") == "cosine":  # to 0 over the run's epochs: the last epoch settles
            return [opt], [torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, int(self.trainer.max_epochs)))]
        return opt


def load_teacher(path: str | Path, map_location: str | torch.device = "cpu",
                 flag: str = "model.teacher.ckpt") -> LitTeacher:
    """A trained teacher from its checkpoint (``core.checkpoints``: safe, clear errors), in eval mode."""
    ckpt = read_checkpoint(path, "teacher", flag=flag, map_location=map_location)
    hp = ckpt["hyper_parameters"]
    teacher = LitTeacher(hp["model"], hp["data_info"], pretrained=False)
    try:
        teacher.load_state_dict(ckpt["state_dict"])
    except RuntimeError as e:  # e.g. a checkpoint of the older patch-cutting regions backbone
        raise ValueError(f"{path}: its weights do not fit the teacher this version builds from its config "
                         f"({str(e).splitlines()[0]}); train it again with python train.py model=teacher") from None
    return teacher.to(map_location).eval()
