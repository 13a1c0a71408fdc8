"""Evaluate a policy in closed loop: ``python eval.py ckpt=PATH [disturbance=visual] [episodes=N]``.

Runs the benign protocol and, when ``disturbance`` is not ``none``, the same
scenes with the disturbance (every episode counts; the table's ``<name>, going
well`` row is the paper's rate), one benign protocol per held-out scene factor
in ``factors`` (``factors=[light,table,camera,distractors]`` or ``all``), and
writes results.json / results.md / results.csv into the run folder. Each
protocol is saved as it finishes: the same command with the same ``out=``
after a kill runs only the protocols still missing.
``ee_floor=0.01`` keeps a trained policy's joint targets with the grasp point at least 1 cm above the table
(``sim.guard``; beyond the paper). ``policy=expert|blind_expert|random`` gives Table 1's ceiling and floors through the same
runner (blind_expert: the expert acting on a random candidate object, knowing all but the command).
Scenes come from the test seed range (``seed_range=val`` for tuning: ``core.seeds``).
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf


def policy_under_test(cfg: DictConfig) -> tuple[dict, dict]:
    """(policy spec, results meta) from ``ckpt`` or ``policy``; checkpoint errors come here, before any work."""
    from tfa_lightning.rollout.policies import read_policy_checkpoint  # core.checkpoints: clear errors

    if (cfg.ckpt is None) == (cfg.policy is None):
        raise ValueError("give exactly one of ckpt=PATH (a trained policy) or policy=expert|blind_expert|random")
    if cfg.policy is not None:
        if cfg.policy not in ("expert", "blind_expert", "random"):
            raise ValueError(f"policy={cfg.policy!r}: use expert, blind_expert or random (or ckpt=PATH)")
        if cfg.get("ee_floor") is not None:
            raise ValueError(f"ee_floor={cfg.ee_floor!r} applies to a trained policy (ckpt=PATH), not policy={cfg.policy}")
        spec = {"kind": cfg.policy, "mode": cfg.random_mode}
        return spec, {"method": cfg.policy, "task": "push"}
    from tfa_lightning.lit.policy import trained_action
    from tfa_lightning.models.mdn import check_action
    from tfa_lightning.sim.guard import check_floor

    action = cfg.get("action")  # null: the checkpoint's own rule
    if action is not None:
        check_action(action, key="action")
    floor = check_floor(cfg.get("ee_floor"), key="ee_floor")  # before the checkpoint is read, like action
    path = Path(hydra.utils.to_absolute_path(cfg.ckpt))
    hp = read_policy_checkpoint(path, flag="ckpt")["hyper_parameters"]
    spec = {"kind": "checkpoint", "path": str(path), "action": action}
    task = hp["model"].get("task") or hp["data_info"].get("task")
    meta = {"method": hp["model"]["name"], "ckpt": str(path), "task": task,
            "action": action or trained_action(hp["model"]),
            "image_size": hp["data_info"].get("image_size"), "training_seed": hp["model"].get("training_seed")}
    if floor is not None:  # in the results' settings only when set: results made before the option still resume
        spec["ee_floor"] = meta["ee_floor"] = floor
    return spec, meta


def held_out_factors(factors) -> list[str]:
    """``factors=light`` / ``[light,camera]`` / ``all``: the scene-factor protocols, one per factor."""
    from tfa_lightning.sim.factors import FACTORS, check_factors

    if factors is None:
        return []
    names = [factors] if isinstance(factors, str) else list(factors)
    return list(FACTORS) if names == ["all"] else list(check_factors(names, key="factors"))


def figure_teacher(cfg: DictConfig, spec: dict) -> Path | None:
    """The teacher whose masks the gorilla figure shows as row m (``teacher=auto|PATH|null``)."""
    import json

    if cfg.teacher is None or spec["kind"] != "checkpoint":
        return None
    if cfg.teacher != "auto":
        path = Path(hydra.utils.to_absolute_path(cfg.teacher))
        if not path.is_file():
            raise FileNotFoundError(f"teacher={cfg.teacher}: no such file; give a teacher checkpoint, auto or null")
        return path
    summary = Path(spec["path"]).parent.parent / "summary.json"  # <run>/checkpoints/x.ckpt -> <run>/summary.json
    try:
        found = json.loads(summary.read_text()).get("teacher_ckpt")
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return Path(found) if found and Path(found).is_file() else None


@hydra.main(version_base="1.3", config_path="conf", config_name="eval")
def main(cfg: DictConfig) -> float:
    from tfa_lightning.pipeline import run_folder_guard

    with run_folder_guard():  # an evaluation that fails before writing anything leaves no run folder
        return evaluate_policy(cfg)


def evaluate_policy(cfg: DictConfig) -> float:
    from hydra.core.hydra_config import HydraConfig

    from tfa_lightning.report import tables
    from tfa_lightning.rollout.evaluate import resolve_commands
    from tfa_lightning.rollout.protocol import overall_rate, run_protocols

    spec, meta = policy_under_test(cfg)
    out = Path(cfg.out or HydraConfig.get().runtime.output_dir)
    task = OmegaConf.select(cfg, "task.name") or meta["task"]
    if task is None:
        raise ValueError(f"{cfg.ckpt} does not say which task it was trained on: give task=push|pick|all")
    commands = resolve_commands(OmegaConf.select(cfg, "task.commands") or task)
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    if meta.get("image_size"):
        sim["image_size"] = meta["image_size"]  # the network only reads frames of its training size
    protocols: dict[str, dict | None] = {"benign": None}
    choice = HydraConfig.get().runtime.choices.get("disturbance", "none")
    if choice != "none":
        protocols[choice] = OmegaConf.to_container(cfg.disturbance, resolve=True)
    factors = held_out_factors(cfg.factors)
    protocols.update({name: None for name in factors})  # benign, on scenes changed by one factor
    meta.update(task=task)
    complete = (out / "results.json").exists()
    if not complete:
        print(f"evaluating into {out}; if this is interrupted, the same command with out={out} finishes it")
    payload = run_protocols(spec, meta, commands, sim, protocols, out, episodes=cfg.episodes,
                            start_seed=cfg.start_seed, workers=cfg.workers, n_videos=cfg.n_videos, out_flag="out",
                            seed_range=cfg.seed_range, factors={name: [name] for name in factors},
                            teacher=figure_teacher(cfg, spec))
    if complete:
        print(f"nothing to run: {out} already holds these results, with these settings")
    print(tables.markdown(tables.table_rows(payload)), end="")
    print(f"results: {out / 'results.json'}")
    return overall_rate(payload)


if __name__ == "__main__":
    main()
