"""Frames of a policy's episodes beside the scripted expert's on the same scenes, one row each.

    python docs/results/session30-peak/stall_frames.py RESULTS_JSON SEED[,SEED...] OUT.png

Reruns each scene of RESULTS_JSON with its checkpoint (and the torch seed evaluate() uses), then the expert on
the same scene. Per scene two rows, 3x enlarged: the policy at steps 0, 10, 15, 20, 30, 60, 120 and the
expert at steps 0, 10, 15, 20, 30, 40, 60 (the last frame when the episode is shorter).
"""

import json
import sys

import imageio
import numpy as np
import torch

from tfa_lightning.core.commands import parse_command
from tfa_lightning.rollout.policies import build_policy
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv


def row(frames: np.ndarray, steps: list[int]) -> np.ndarray:
    return np.concatenate([np.kron(frames[min(t, len(frames) - 1)], np.ones((3, 3, 1), np.uint8)) for t in steps], 1)


def main(results: str, seeds: str, out: str) -> None:
    torch.set_num_threads(1)
    r = json.load(open(results))
    env = TabletopEnv(sim=r["meta"]["sim"], disturbance=None)
    policy = build_policy({"kind": "checkpoint", "path": r["meta"]["ckpt"], "action": r["meta"].get("action")}, env)
    expert = build_policy({"kind": "expert"}, env)
    rows = []
    for seed in (int(s) for s in seeds.split(",")):
        ep = next(e for e in r["protocols"]["benign"]["episodes"] if int(e["seed"]) == seed)
        torch.manual_seed(seed)
        rows.append(row(run_episode(env, policy, parse_command(ep["command"]), seed, record=True).frames,
                        [0, 10, 15, 20, 30, 60, 120]))
        rows.append(row(run_episode(env, expert, parse_command(ep["command"]), seed, record=True).frames,
                        [0, 10, 15, 20, 30, 40, 60]))
    env.close()
    imageio.imwrite(out, np.concatenate(rows, 0))


if __name__ == "__main__":
    main(*sys.argv[1:4])
