"""One closed-loop episode of a policy checkpoint on push's DART scenes: its joints and action - joints.

    python docs/results/session28-delta/joint_probe.py CKPT SEED "push the red bowl from left to right" DATA

Prints success, failure and, at a few steps, the action sent minus the measured joints and the joints
themselves (rad; gripper last). DATA: the dataset whose sim settings the run trained on.
"""

import json
import sys

import numpy as np
import torch

from tfa_lightning.core.commands import parse_command
from tfa_lightning.rollout.policies import build_policy
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv

ckpt, seed, command, data = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
torch.set_num_threads(1)
sim = json.load(open(f"{data}/manifest.json"))["settings"]["sim"]
env = TabletopEnv(sim=sim, disturbance=None)
policy = build_policy({"kind": "checkpoint", "path": ckpt, "sample": None}, env)
torch.manual_seed(seed)
r = run_episode(env, policy, parse_command(command), seed, record=True)
print(r.success, r.failure, r.steps)
np.set_printoptions(precision=3, suppress=True, linewidth=150)
for t in [*range(0, 30, 3), 60, 100]:
    print(t, "action - joints", r.actions[t] - r.states[t], "joints", r.states[t])
env.close()
