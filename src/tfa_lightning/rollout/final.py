"""train.py's last step: the trained policy, the expert (ceiling) and a random policy (floor) in one table."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from tfa_lightning.report import tables
from tfa_lightning.rollout.protocol import overall_rate, run_protocols
from tfa_lightning.sim.commands import Command


def final_evaluation(cfg: DictConfig, ckpt: Path, commands: Sequence[Command], out_dir: Path,
                     epochs: int) -> dict[str, Any]:
    """Benign rollouts of ``ckpt`` and of the two baselines; writes ``out_dir/eval/epoch_NNN``
    (a run resumed for more epochs gets a folder of its own: results are never overwritten)."""
    fe = cfg.final_eval
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    root = out_dir / "eval" / f"epoch_{epochs:03d}"
    runs = [("policy", {"kind": "checkpoint", "path": str(ckpt), "sample": None}, str(cfg.model.name), int(fe.episodes))]
    if int(fe.baseline_episodes) > 0:
        runs += [("expert", {"kind": "expert"}, "expert", int(fe.baseline_episodes)),
                 ("random", {"kind": "random", "mode": "uniform"}, "random", int(fe.baseline_episodes))]
    payloads = {}
    for folder, spec, method, episodes in runs:
        meta = {"method": method, "task": cfg.task.name, "ckpt": str(ckpt) if folder == "policy" else None}
        payloads[folder] = run_protocols(spec, meta, commands, sim, {"benign": None}, root / folder,
                                         episodes=episodes, start_seed=int(fe.start_seed),
                                         workers=int(fe.workers), n_videos=2 if folder == "policy" else 0)
    rows = tables.combine([root / folder / "results.json" for folder, *_ in runs])
    table = tables.markdown(rows)
    (root / "table.md").write_text(table)
    tables.write_csv(rows, root / "table.csv")
    print(table, end="")
    return {
        "success": overall_rate(payloads["policy"]),
        "results": str(root / "policy" / "results.json"),
        "table": str(root / "table.md"),
        **{f"{k}_success": overall_rate(v) for k, v in payloads.items() if k != "policy"},
    }
