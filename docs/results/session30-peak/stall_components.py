"""The MDN's components along one episode of an evaluation: weight, and distance from the arm's joints.

    python docs/results/session30-peak/stall_components.py RESULTS_JSON SCENE_SEED [--every 3] [--steps 80]

Reruns the episode (the checkpoint, command and torch seed of RESULTS_JSON's record, as evaluate() does)
with the policy's own rule and prints, every few steps, the four heaviest components: their weight
alpha and the largest joint gap between their mean and the measured joints (mrad); then which component
``mode`` (the heaviest) and ``peak`` (highest mixture density) pick.
"""

from __future__ import annotations

import argparse
import json

import torch

from tfa_lightning.core.commands import parse_command
from tfa_lightning.rollout.policies import build_policy
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("seed", type=int)
    ap.add_argument("--every", type=int, default=3)
    ap.add_argument("--steps", type=int, default=80)
    args = ap.parse_args()
    torch.set_num_threads(1)
    r = json.load(open(args.results))
    ep = next(e for e in r["protocols"]["benign"]["episodes"] if int(e["seed"]) == args.seed)
    env = TabletopEnv(sim=r["meta"]["sim"], disturbance=None)
    policy = build_policy({"kind": "checkpoint", "path": r["meta"]["ckpt"], "action": r["meta"].get("action")}, env)
    m, seen = policy.module, []
    m.motor.register_forward_hook(lambda mod, inp, out: seen.append(out[0]))  # MDNParams of the window
    torch.manual_seed(ep["seed"])  # as evaluate() seeds each episode
    res = run_episode(env, policy, parse_command(ep["command"]), ep["seed"], record=True)
    env.close()
    rec = res.record()
    print(f"{ep['command']} seed {ep['seed']} ({policy.action}): failure {rec['failure']}, "
          f"longest stand-still {rec['still_steps']} steps")
    for t in range(0, min(args.steps, len(seen), len(res.states)), args.every):
        p = type(seen[t])(*(x[0, -1] for x in seen[t]))  # the last step of the window: the action's
        alpha = p.log_alpha.exp()
        gap = (m.denormalise_target(p.mu)[:, :7] - torch.as_tensor(res.states[t][:7])).abs().max(1).values * 1000
        density = torch.stack([p.log_prob(p.mu[k]) for k in range(len(alpha))])
        top = alpha.argsort(descending=True)[:4]
        print(f"step {t:3d}: " + "  ".join(f"k{int(k):02d} a={alpha[k]:.2f} {gap[k]:5.1f}" for k in top)
              + f"  | mode k{int(alpha.argmax()):02d} {gap[alpha.argmax()]:5.1f}, peak k{int(density.argmax()):02d} "
              f"{gap[density.argmax()]:5.1f} mrad")


if __name__ == "__main__":
    main()
