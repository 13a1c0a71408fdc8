"""Evaluate a policy in closed loop: ``python eval.py ckpt=PATH [disturbance=visual] [episodes=N]``.

Runs the benign protocol and, when ``disturbance`` is not ``none``, the same
scenes with the disturbance (only episodes in which it fired count), and
writes results.json / results.md / results.csv into the run folder.
``policy=expert|random`` gives Table 1's ceiling and floor through the same runner.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

GENERATOR_MODELS = ("vae", "wo_tfa", "tfa")  # models whose generator gives x', m' (the gorilla figure)


def policy_under_test(cfg: DictConfig) -> tuple[dict, dict]:
    """(policy spec, results meta) from ``ckpt`` or ``policy``; checkpoint errors come here, before any work."""
    from tfa_lightning.rollout.policies import read_policy_checkpoint

    if (cfg.ckpt is None) == (cfg.policy is None):
        raise ValueError("give exactly one of ckpt=PATH (a trained policy) or policy=expert|random")
    if cfg.policy is not None:
        if cfg.policy not in ("expert", "random"):
            raise ValueError(f"policy={cfg.policy!r}: use expert or random (or ckpt=PATH)")
        spec = {"kind": cfg.policy, "mode": cfg.random_mode}
        return spec, {"method": cfg.policy, "task": "push"}
    path = Path(hydra.utils.to_absolute_path(cfg.ckpt))
    hp = read_policy_checkpoint(path)["hyper_parameters"]
    spec = {"kind": "checkpoint", "path": str(path), "sample": cfg.sample}
    task = hp["model"].get("task") or hp["data_info"].get("task")
    return spec, {"method": hp["model"]["name"], "ckpt": str(path), "task": task,
                  "image_size": hp["data_info"].get("image_size")}


@hydra.main(version_base="1.3", config_path="conf", config_name="eval")
def main(cfg: DictConfig) -> float:
    from hydra.core.hydra_config import HydraConfig

    from tfa_lightning.report import tables
    from tfa_lightning.report.gorilla import gorilla_figure, write_video
    from tfa_lightning.rollout.evaluate import evaluate, resolve_commands

    spec, meta = policy_under_test(cfg)
    out = Path(cfg.out or HydraConfig.get().runtime.output_dir)
    tables.check_free(out)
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
    meta.update(task=task, episodes_per_command=cfg.episodes, start_seed=cfg.start_seed, sim=sim,
                disturbances={k: v for k, v in protocols.items() if v is not None})
    gorilla = spec["kind"] == "checkpoint" and meta["method"] in GENERATOR_MODELS

    records = {}
    for name, disturbance in protocols.items():
        results = evaluate(
            spec, commands, cfg.episodes, start_seed=cfg.start_seed, sim=sim, disturbance=disturbance,
            workers=cfg.workers, keep_frames=cfg.n_videos,
            keep_reconstructions=cfg.n_videos if gorilla and disturbance is not None else 0, progress=True,
        )
        records[name] = [r.record() for r in results]
        kept = [r for r in results if r.frames is not None]
        for r in kept:
            write_video(r.frames, out / "videos" / f"{name}_{r.seed}.mp4")
        shown = [r for r in kept if r.reconstructions is not None]
        if shown:  # an episode in which the disturbance fired, when one did
            r = next((r for r in shown if r.disturbances), shown[0])
            print(f"gorilla figure: {gorilla_figure(r, out / f'gorilla_{name}_{r.seed}.png')}")

    payload = tables.results_payload(records, meta)
    tables.write_results(out, payload)
    print(tables.markdown(tables.table_rows(payload)), end="")
    print(f"results: {out / 'results.json'}")
    return float(payload["protocols"]["benign"]["aggregate"]["overall"]["rate"])


if __name__ == "__main__":
    main()
