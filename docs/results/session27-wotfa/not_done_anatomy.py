"""Where a policy's unfinished pushes (failure ``not_done``) end, from a benign evaluation's results.json.

    python docs/results/session27-wotfa/not_done_anatomy.py RESULTS_JSON [CKPT]

Reruns each not_done test episode with the checkpoint the results name (or CKPT), on the same scene seed and
torch seed as the evaluation (it reproduces the failure), and sorts it as ``report.tables``' failure table
does (its records have the fields since session 27):

- ``stalled``: the hand stood still (``rollout.runner.STILL``) ``tables.STALL_STEPS`` steps in a row;
- ``short``: not stalled, the target moved ``tables.SHORT`` of the way (7.5 cm of a push's 15) or further;
- ``missed``: the rest: the hand ended beside, past or above the target.

It also prints where the hand ended, from the target (along the push, across it, up).
"""

import json
import sys

import numpy as np
import torch

from tfa_lightning.core.commands import parse_command
from tfa_lightning.report.tables import SHORT, STALL_STEPS
from tfa_lightning.rollout.policies import build_policy
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv


def main(results: str, ckpt: str | None = None) -> None:
    r = json.load(open(results))
    ckpt = ckpt or r["meta"]["ckpt"]
    episodes = [e for e in r["protocols"]["benign"]["episodes"] if e["failure"] == "not_done"]
    env = TabletopEnv(sim=r["meta"]["sim"], disturbance=None)
    policy = build_policy({"kind": "checkpoint", "path": ckpt, "sample": None}, env)
    kinds = {"stalled": 0, "short": 0, "missed": 0, "not reproduced": 0}
    for e in episodes:
        torch.manual_seed(e["seed"])  # as evaluate() seeds each episode
        rec = run_episode(env, policy, parse_command(e["command"]), e["seed"]).record()
        w = env.unwrapped.world
        rel = w.ee_position() - w.position(w.target.uid)
        across = np.array([-w.right[1], w.right[0]])
        still, pushed = rec["still_steps"], rec["progress"]
        kind = ("not reproduced" if rec["failure"] != "not_done" else "stalled" if still >= STALL_STEPS
                else "short" if pushed >= SHORT else "missed")
        kinds[kind] += 1
        print(f"{e['seed']} {e['command'][5:-19]:28s} {kind:8s} still {still:3d} steps, progress {pushed:.2f}, "
              f"hand from target: along {rel[:2] @ w.right[:2]:+.3f} across {rel[:2] @ across:+.3f} up {rel[2]:+.3f}",
              flush=True)
    env.close()
    print(f"{len(episodes)} not_done episodes of {ckpt}: " + ", ".join(f"{k} {n}" for k, n in kinds.items()))


if __name__ == "__main__":
    main(*sys.argv[1:])
