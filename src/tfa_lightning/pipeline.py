"""What ``train.py`` does, step by step: data -> teacher -> masks -> policy -> evaluation.

Each step reuses what an earlier run made (a dataset, a teacher, a mask cache)
and makes it when missing, so ``python train.py model=tfa task=push`` works on
a fresh machine and a sweep (``-m model=vae,tfa``) trains one teacher, not two.
"""

from __future__ import annotations

import json
import logging
import shutil
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning.pytorch as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import get_class, instantiate
from lightning.pytorch.loggers import WandbLogger
from omegaconf import DictConfig, OmegaConf

from tfa_lightning.core.checkpoints import read_checkpoint
from tfa_lightning.core.commands import VOCAB, Command, commands_for_task, parse_command
from tfa_lightning.core.cpu import cpu_settings
from tfa_lightning.core.files import atomic_path, digest, json_bytes, write_json_atomic, write_text_atomic
from tfa_lightning.data.datasets import check_dagger, check_targets
from tfa_lightning.data.manifest import read_manifest
from tfa_lightning.lit.loggers import ContinuingCSVLogger
from tfa_lightning.lit.mask_cache import build_mask_cache, build_oracle_mask_cache
from tfa_lightning.report import tables
from tfa_lightning.rollout.collect import collect_dataset
from tfa_lightning.rollout.protocol import overall_rate, run_protocols

log = logging.getLogger(__name__)


def plain(cfg: Any) -> Any:
    """A resolved plain container (what checkpoints may hold: no DictConfig)."""
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg


def config_hash(*parts: Any) -> str:
    return digest(json_bytes([plain(p) for p in parts]), algo="sha1", length=10)


# Teacher config keys added after teachers were cached, each with the value at which it trains the teacher
# trained before the key existed. At that value a key stays out of the cache key, so adding an option does
# not retrain (or orphan) every cached teacher.
TEACHER_KEYS_ADDED = {"scheduler": "none", "agree_weight": 0.0, "query": "sentence", "follow_gate": "none",
                      "mil_balance": False, "follow_floor": 0.0, "mil_background_weight": 0.0,
                      "mil_background_start": 0, "mil_background_stop": None}


def teacher_key(teacher: Any, manifest_hash: str) -> str:
    """The cache key of a teacher config trained on a dataset (its manifest's hash)."""
    t = {k: v for k, v in plain(teacher).items() if k not in TEACHER_KEYS_ADDED or v != TEACHER_KEYS_ADDED[k]}
    return config_hash(t, manifest_hash)


def task_commands(cfg: DictConfig):
    """The commands this run trains and evaluates on (``task.commands`` may narrow them)."""
    chosen = cfg.task.get("commands")
    if not chosen:
        return commands_for_task(cfg.task.name)
    commands = tuple(parse_command(str(c)) for c in chosen)
    wrong = [c.sentence for c in commands if cfg.task.name != "all" and c.task != cfg.task.name]
    if wrong:
        raise ValueError(f"task.commands {wrong} are not {cfg.task.name!r} commands; set task={wrong[0].split()[0]} or task=all")
    return commands


# ----------------------------------------------------------------------------- data


def ensure_dataset(cfg: DictConfig) -> Path:
    """The run's episode folders, collected with the scripted expert when missing or incomplete.

    ``collect_dataset`` is idempotent (a complete dataset costs a check per episode), re-collects
    damaged episodes, and is what refuses a dataset made with other settings, so it is called every
    time; its messages name train.py's options (``data_root=``, ``data_overwrite=true``).
    """
    root = Path(cfg.data.root)
    collect_dataset(
        out=root,
        task=cfg.task.name,
        episodes_per_command=int(cfg.data.episodes_per_command),
        seed=cfg.data.collect_seed,
        workers=int(cfg.data.collect_workers),
        sim=plain(cfg.sim),
        overwrite=bool(cfg.data_overwrite),
        spelling={"out": "data_root", "overwrite": "data_overwrite", "expert_noise": "data.expert_noise"},
        expert_noise=plain(cfg.data.get("expert_noise")),
    )
    return root


def dagger_roots(cfg: DictConfig) -> list[Path]:
    """``data.dagger``: DAgger folders (dagger.py) whose episodes join the train split, each checked
    against the run's demonstrations (``data.datasets.check_dagger``)."""
    given = cfg.data.get("dagger") or []
    if isinstance(given, str):
        raise ValueError(f"data.dagger={given!r}: give a list of folders, data.dagger=[DIR] (or [A,B])")
    roots = [Path(str(d)).expanduser().resolve() for d in given]
    demos = read_manifest(Path(cfg.data.root))
    for r in roots:
        check_dagger(r, demos, Path(cfg.data.root))
    return roots


# ----------------------------------------------------------------------------- teacher


def given_teacher(cfg: DictConfig) -> Path | None:
    """``model.teacher.ckpt`` checked (exists, is a teacher), or None when train.py should train one."""
    given = (cfg.model.get("teacher") or {}).get("ckpt")
    if not given:
        return None
    path = Path(str(given)).expanduser()
    if not path.exists():
        raise FileNotFoundError(
            f"model.teacher.ckpt={given}: no such file. Give the path of a teacher checkpoint "
            f"(python train.py model=teacher task={cfg.task.name} makes one), or leave it null "
            "to let train.py train one on this dataset."
        )
    info = read_checkpoint(path, "teacher", flag="model.teacher.ckpt")["hyper_parameters"]["data_info"]
    wanted = {"vocabulary size": (len(VOCAB), info.get("vocab_size")),
              "image size": (int(cfg.sim.image_size), info.get("image_size"))}  # the data's frames
    for what, (run, teacher) in wanted.items():
        if teacher is not None and int(teacher) != run:
            raise ValueError(f"model.teacher.ckpt={given}: a teacher for {what} {teacher}, but this run "
                             f"(task={cfg.task.name}, scale={cfg.scale.name}) has {what} {run}. Give a teacher "
                             "trained on this run's data, or leave model.teacher.ckpt null to train one.")
    unseen = sorted({c.sentence for c in task_commands(cfg)} - set(info.get("commands") or []))
    if info.get("commands") is not None and unseen:  # older teachers did not record their commands
        raise ValueError(f"model.teacher.ckpt={given}: the teacher was never trained on {unseen} "
                         f"(it knows {len(info['commands'])} commands: {info['commands']}), which this run "
                         f"(task={cfg.task.name}) uses. Give a teacher of task={cfg.task.name} or task=all, "
                         "or leave model.teacher.ckpt null to train one.")
    return path


def oracle_masks_wanted(cfg: DictConfig) -> bool:
    """``model.teacher.oracle``: the masks from the target's recorded pixels (``lit.mask_cache``), no teacher."""
    teacher = cfg.model.get("teacher") or {}
    if not teacher.get("oracle"):
        return False
    if teacher.get("ckpt"):
        raise ValueError(f"model.teacher.oracle=true with model.teacher.ckpt={teacher.get('ckpt')}: the oracle's "
                         "masks need no teacher; set model.teacher.ckpt=null, or model.teacher.oracle=false")
    return True


def oracle_sigma_px(cfg: DictConfig) -> float:
    """The oracle mask's smoothing in pixels: the teacher's Gaussian (``teacher.mask.sigma`` grid cells) at this
    frame size, so the oracle differs from a teacher's mask in where it lies, not in how sharp it is."""
    return float(cfg.teacher.mask.sigma) * int(cfg.sim.image_size) / int(cfg.teacher.grid)


def ensure_teacher(cfg: DictConfig, root: Path) -> Path:
    """The teacher checkpoint for this policy: ``model.teacher.ckpt`` or one trained (once) on ``root``."""
    given = given_teacher(cfg)
    if given is not None:
        return given
    manifest_hash = digest(root / "manifest.json", algo="sha1", length=10)
    key = teacher_key(cfg.teacher, manifest_hash)
    path = Path(cfg.teacher_root) / key / "teacher.ckpt"
    if path.is_file():
        log.info("reusing teacher %s", path)
        return path
    log.info("no teacher given: training one on %s (-> %s)", root, path)
    L.seed_everything(0, workers=True)  # the shared teacher is the same whichever run (seed=...) trains it
    return fit_teacher(cfg, cfg.teacher, root, path)


def build_module(model: Any, data_info: dict) -> L.LightningModule:
    """The LightningModule a model config names (its ``_target_``: LitPolicy, LitTeacher), given the
    whole config as ``model`` (what checkpoints save) and the dataset's ``data_info``."""
    model = plain(model)
    return instantiate({"_target_": model["_target_"]}, model=model, data_info=data_info,
                       _recursive_=False, _convert_="all")


def fit_teacher(cfg: DictConfig, tcfg: DictConfig, root: Path, path: Path, loggers: list | None = None) -> Path:
    """Train the attention teacher on the frames of ``root`` and save it atomically at ``path``."""
    dm = instantiate(cfg.data, root=str(root), mode="frames", batch_size=int(tcfg.batch_size),
                     subsample=int(tcfg.frame_subsample), robot_in_labels=bool(tcfg.get("robot_in_labels", False)))
    dm.setup("fit")
    module = build_module(tcfg, dm.data_info)
    work = path.parent
    work.mkdir(parents=True, exist_ok=True)
    if loggers is None:
        loggers = [L.loggers.CSVLogger(str(work), name="csv", version="")]
    trainer_kwargs = {k: v for k, v in plain(cfg.trainer).items() if k != "_target_"}
    trainer_kwargs.update(max_epochs=int(tcfg.epochs), default_root_dir=str(work), logger=loggers,
                          enable_checkpointing=False)
    trainer = L.Trainer(**trainer_kwargs)
    trainer.fit(module, datamodule=dm)
    with atomic_path(path) as tmp:
        trainer.save_checkpoint(str(tmp))
    return path


# ----------------------------------------------------------------------------- checkpoints


@dataclass(frozen=True)
class Resume:
    """The checkpoint a run resumes from (``ckpt_path``), as read from it."""

    path: Path
    epoch: int  # the last epoch it finished (0-based)
    step: int  # Lightning's logging step there (batches stepped): where metrics.csv continues
    finished: bool  # its training already reached trainer.max_epochs


def resolve_resume(cfg: DictConfig, out_dir: Path) -> Resume | None:
    """``ckpt_path``: None, a path or "last"; refuses to reuse a folder holding another run."""
    ckpt_dir = out_dir / "checkpoints"
    teacher = cfg.model.name == "teacher"
    if cfg.ckpt_path is None:
        if ckpt_dir.exists() and any(ckpt_dir.iterdir()):
            resume = "" if teacher else "Resume it with ckpt_path=last, or start"
            raise FileExistsError(
                f"{out_dir} already holds checkpoints of a run with this name. {resume or 'Start'} a new one with "
                "another name=... (or seed=...); nothing was overwritten."
            )
        return None
    if teacher:
        raise ValueError(f"ckpt_path={cfg.ckpt_path}: model=teacher runs are not resumed (a teacher is trained "
                         "whole); drop ckpt_path, and give another name=... if the run folder holds a teacher")
    last = str(cfg.ckpt_path) == "last"
    path = ckpt_dir / "last.ckpt" if last else Path(str(cfg.ckpt_path))
    if last and not path.exists():
        raise FileNotFoundError(f"ckpt_path=last: {path} does not exist; nothing to resume (a run of this name "
                                "saves it after its first epoch); drop ckpt_path to start the run")
    ckpt = read_checkpoint(path, "policy", flag="ckpt_path", model=str(cfg.model.name),
                           image_size=int(cfg.model.image_size))
    epoch = int(ckpt.get("epoch", 0))
    loop = ckpt.get("loops", {}).get("fit_loop", {}).get("epoch_loop.state_dict", {})
    max_epochs = cfg.trainer.get("max_epochs")
    finished = max_epochs is not None and int(max_epochs) >= 0 and epoch + 1 >= int(max_epochs)
    return Resume(path, epoch, int(loop.get("_batches_that_stepped", ckpt.get("global_step", 0))), finished)


# ----------------------------------------------------------------------------- the main job


WANDB_ID = "wandb_id.txt"  # in the run folder: a resumed run continues the same wandb run


def wandb_id(out_dir: Path, resume: Resume | None) -> str:
    """The run's wandb id: the one kept in the run folder when resuming, else a new one (kept there)."""
    path = out_dir / WANDB_ID
    if resume is not None and path.is_file() and path.read_text().strip():
        return path.read_text().strip()
    run_id = uuid.uuid4().hex[:8]
    write_text_atomic(path, run_id + "\n")
    return run_id


def instantiate_loggers(cfg: DictConfig, out_dir: Path, resume: Resume | None = None) -> list:
    """The configured loggers, continuing a resumed run's metrics.csv and wandb run."""
    loggers = []
    for v in (cfg.get("logger") or {}).values():
        if v is None or "_target_" not in v:
            continue
        cls, extra = get_class(v._target_), {}
        if issubclass(cls, WandbLogger):
            extra["id"] = wandb_id(out_dir, resume)
        if issubclass(cls, ContinuingCSVLogger) and resume is not None:
            extra["keep"] = (resume.epoch, resume.step)
        loggers.append(instantiate(v, **extra))
    return loggers


def instantiate_callbacks(cfg: DictConfig) -> list:
    return [instantiate(v) for v in (cfg.get("callbacks") or {}).values() if v is not None and "_target_" in v]


def train(cfg: DictConfig) -> dict[str, Any]:
    """The whole job for one config; returns the summary also written to ``summary.json``."""
    cpu_settings(int(cfg.torch_threads))  # and denormals flushed: trained weights otherwise slow each step ~1.5x
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    commands = task_commands(cfg)  # bad words in task.commands fail here, before any work
    check_targets(str(cfg.data.targets), int(cfg.data.target_offset), cfg.data.get("gripper_offset"))  # and a delta target that cannot act
    resume = resolve_resume(cfg, out_dir)
    if resume is not None and resume.finished and (out_dir / "summary.json").is_file():
        log.warning("%s holds a finished run (%d of %d epochs; %s): nothing to do, nothing changed. To train it "
                    "longer, resume with a larger trainer.max_epochs=N; to evaluate it again, python eval.py ckpt=...",
                    out_dir, resume.epoch + 1, int(cfg.trainer.max_epochs), out_dir / "summary.json")
        return json.loads((out_dir / "summary.json").read_text())
    oracle = bool(cfg.model.get("use_masks")) and oracle_masks_wanted(cfg)  # a teacher given beside it fails here
    if cfg.model.get("use_masks") and not oracle:
        given_teacher(cfg)  # a missing or wrong teacher file fails here, before any work
    L.seed_everything(int(cfg.seed), workers=True)
    root = ensure_dataset(cfg)
    summary: dict[str, Any] = {"name": cfg.name, "model": cfg.model.name, "task": cfg.task.name, "data": str(root)}

    if cfg.model.name == "teacher":
        path = out_dir / "checkpoints" / "teacher.ckpt"
        path.parent.mkdir(parents=True, exist_ok=True)
        fit_teacher(cfg, cfg.model, root, path, loggers=instantiate_loggers(cfg, out_dir))
        summary["teacher_ckpt"] = str(path)
        _write_summary(out_dir, summary)
        return summary

    dagger = dagger_roots(cfg)  # checked before the teacher trains
    mask_dir = None
    if oracle:
        sigma = oracle_sigma_px(cfg)
        mask_dir = build_oracle_mask_cache(root, sigma)
        for extra in dagger:
            build_oracle_mask_cache(extra, sigma)
        summary.update(masks="oracle", mask_dir=str(mask_dir))
    elif cfg.model.get("use_masks"):
        teacher = ensure_teacher(cfg, root)
        mask_dir = build_mask_cache(teacher, root)
        for extra in dagger:  # the same teacher's masks: the same key, in each folder
            build_mask_cache(teacher, extra)
        summary.update(teacher_ckpt=str(teacher), mask_dir=str(mask_dir))
    if dagger:
        summary["dagger"] = [str(d) for d in dagger]
    # The policy starts from the same random state whether this run trained the shared teacher or found it.
    L.seed_everything(int(cfg.seed), workers=True)

    dm = instantiate(cfg.data, root=str(root), mode="windows", commands=[c.sentence for c in commands],
                     mask_dir=None if mask_dir is None else str(mask_dir), dagger=[str(d) for d in dagger])
    dm.setup("fit")
    # eval.py reads the task and the training seed (tables merge over it) from the checkpoint
    model_cfg = dict(plain(cfg.model), task=cfg.task.name, training_seed=int(cfg.seed))
    module = build_module(model_cfg, dm.data_info)
    if cfg.get("channels_last", False):
        module.to(memory_format=torch.channels_last)
    trainer: L.Trainer = instantiate(cfg.trainer, logger=instantiate_loggers(cfg, out_dir, resume) or False,
                                     callbacks=instantiate_callbacks(cfg))
    trainer.fit(module, datamodule=dm, ckpt_path=None if resume is None else str(resume.path))
    best = _best_checkpoint(trainer, out_dir)
    summary.update(best_ckpt=str(best) if best else None, epochs=trainer.current_epoch)

    if cfg.final_eval.enabled and best is not None and not trainer.fast_dev_run:
        summary["evaluation"] = final_evaluation(cfg, best, commands, out_dir, epochs=trainer.current_epoch)
    _write_summary(out_dir, summary)
    return summary


def final_evaluation(cfg: DictConfig, ckpt: Path, commands: Sequence[Command], out_dir: Path,
                     epochs: int) -> dict[str, Any]:
    """Benign rollouts of ``ckpt`` and of the baselines (expert, command-blind expert, random) on
    test-range scenes; writes ``out_dir/eval/epoch_NNN`` (a run resumed for more epochs gets a
    folder of its own: results are never overwritten)."""
    fe = cfg.final_eval
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    root = out_dir / "eval" / f"epoch_{epochs:03d}"
    runs = [("policy", {"kind": "checkpoint", "path": str(ckpt), "action": None}, str(cfg.model.name), int(fe.episodes))]
    if int(fe.baseline_episodes) > 0:
        runs += [("expert", {"kind": "expert"}, "expert", int(fe.baseline_episodes)),
                 ("blind_expert", {"kind": "blind_expert"}, "blind_expert", int(fe.baseline_episodes)),
                 ("random", {"kind": "random", "mode": "uniform"}, "random", int(fe.baseline_episodes))]
    payloads = {}
    for folder, spec, method, episodes in runs:
        meta = {"method": method, "task": cfg.task.name, "ckpt": str(ckpt) if folder == "policy" else None,
                "training_seed": int(cfg.seed) if folder == "policy" else None,  # tables merge over it
                "action": str(cfg.model.action) if folder == "policy" else None}
        payloads[folder] = run_protocols(spec, meta, commands, sim, {"benign": None}, root / folder,
                                         episodes=episodes, start_seed=int(fe.start_seed),
                                         workers=int(fe.workers), n_videos=2 if folder == "policy" else 0,
                                         out_flag=None, seed_range="test")
    rows = tables.combine([root / folder / "results.json" for folder, *_ in runs])
    table = tables.markdown(rows)
    write_text_atomic(root / "table.md", table)
    with atomic_path(root / "table.csv") as tmp:
        tables.write_csv(rows, tmp)
    print(table, end="")
    return {
        "success": overall_rate(payloads["policy"]),
        "results": str(root / "policy" / "results.json"),
        "table": str(root / "table.md"),
        **{f"{k}_success": overall_rate(v) for k, v in payloads.items() if k != "policy"},
    }


def _best_checkpoint(trainer, out_dir: Path) -> Path | None:
    """The best checkpoint by rollout success when one was kept, else the last one."""
    callbacks = trainer.checkpoint_callbacks
    for path in [cb.best_model_path for cb in callbacks if cb.monitor] + [cb.last_model_path for cb in callbacks]:
        if path and Path(path).is_file():
            return Path(path)
    if trainer.fast_dev_run:
        return None
    path = out_dir / "checkpoints" / "final.ckpt"
    path.parent.mkdir(parents=True, exist_ok=True)
    trainer.save_checkpoint(str(path))
    return path


def _write_summary(out_dir: Path, summary: dict) -> None:
    write_json_atomic(out_dir / "summary.json", summary)


@contextmanager
def run_folder_guard() -> Iterator[Path]:
    """The Hydra job's run folder; removed again when the job fails while the folder holds nothing but
    what Hydra wrote for this very job (``.hydra/``, the job's log), so a failed start leaves no stub
    ``outputs/<name>/``. A folder that held anything else when the job began (a run being resumed, a
    log of an earlier job) is never removed."""
    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    log_file = out / f"{hc.job.name}.log"
    own = {str(hc.output_subdir), log_file.name}

    def only_hydra() -> bool:
        return out.is_dir() and {p.name for p in out.iterdir()} <= own

    fresh = only_hydra() and (not log_file.exists() or log_file.stat().st_size == 0)
    try:
        yield out
    except Exception:
        if fresh and only_hydra():
            shutil.rmtree(out, ignore_errors=True)
        raise
