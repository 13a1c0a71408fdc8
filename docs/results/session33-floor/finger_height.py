"""How low the fingers go where the hand meets the target: the policy against the scripted expert, same scenes.

    python docs/results/session33-floor/finger_height.py RESULTS_JSON [--object "white plate"] [--limit N]

Reruns the episodes of RESULTS_JSON (benign protocol) whose command names ``--object`` with their checkpoint and
the torch seed evaluate() uses (the records come out the same), then the expert on the same scenes. A probe
around each policy reads the true state at every step: the lowest finger's bottom above the table (its AABB)
while the hand is within reach of the target across the table (``NEAR`` m of its start in x, y), and how far
the target was pushed. The plate's top is 1.6 cm above the table, the boxes' 6 cm: a hand that comes in a few
mm high rides over the plate and still pushes a box. Prints one line per scene and the medians.
"""

import argparse

import numpy as np
import torch

from tfa_lightning.core.commands import parse_command
from tfa_lightning.rollout.policies import rerun_policies
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.robot import FINGER_JOINTS
from tfa_lightning.sim.world import TABLE_Z

NEAR = 0.08  # m: the hand's centre this close to the target (x, y) counts as at it
PUSHED = 0.002  # m along the push since the last step: the hand is pushing it


class Probe:
    """Wraps a policy; at every act reads the lowest finger bottom while the hand is near the target."""

    def __init__(self, policy, env) -> None:
        self.policy, self.world = policy, env.world
        self.needs_state = getattr(policy, "needs_state", False)

    def reset(self, command) -> None:
        self.low: list[float] = []
        self.pushing: list[float] = []  # the same, at the steps the target moved along the push (> PUSHED m more)
        self.progress = 0.0
        self.policy.reset(command)

    def act(self, frame, **kw):
        w = self.world
        hand = w.ee_position()
        if np.linalg.norm(hand[:2] - w.position(w.target.uid)[:2]) < NEAR:
            low = min(w.bc.getAABB(w.robot.uid, f)[0][2] for f in FINGER_JOINTS) - TABLE_Z
            self.low.append(low)
            progress = w.push_progress()
            if progress > self.progress + PUSHED:
                self.pushing.append(low)
            self.progress = max(self.progress, progress)
        return self.policy.act(frame, **kw)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--object", default="white plate")
    ap.add_argument("--limit", type=int, default=20)
    a = ap.parse_args()
    torch.set_num_threads(1)
    r, env, policy, expert = rerun_policies(a.results)
    policy, expert = Probe(policy, env), Probe(expert, env)
    eps = [e for e in r["protocols"]["benign"]["episodes"] if a.object in e["command"]][: a.limit]
    print("| seed | policy: success, failure | same as the record | policy: lowest finger near it (cm) | "
          "policy: median finger while pushing (cm) | expert: success | expert: lowest (cm) | expert: pushing (cm) |")
    print("|---|---|---|---|---|---|---|---|")
    lows = {"policy": [], "expert": [], "policy, failed": [], "policy, succeeded": []}
    pushing = {"policy": [], "expert": []}
    for ep in eps:
        seed = int(ep["seed"])
        torch.manual_seed(seed)
        res = run_episode(env, policy, parse_command(ep["command"]), seed)
        p_low = min(policy.low) if policy.low else float("nan")
        ex = run_episode(env, expert, parse_command(ep["command"]), seed)
        e_low = min(expert.low) if expert.low else float("nan")
        p_push = float(np.median(policy.pushing)) if policy.pushing else float("nan")
        e_push = float(np.median(expert.pushing)) if expert.pushing else float("nan")
        lows["policy"].append(p_low)
        lows["expert"].append(e_low)
        lows["policy, succeeded" if res.success else "policy, failed"].append(p_low)
        pushing["policy"].append(p_push)
        pushing["expert"].append(e_push)
        print(f"| {seed} | {res.success}, {res.failure} | {res.success == ep['success']} | {100 * p_low:.2f} | "
              f"{100 * p_push:.2f} | {ex.success} | {100 * e_low:.2f} | {100 * e_push:.2f} |")
    env.close()
    print()
    for k, v in [*(("lowest, " + k, v) for k, v in lows.items()), *(("pushing, " + k, v) for k, v in pushing.items())]:
        v = np.asarray(v)
        v = v[np.isfinite(v)]
        if len(v):
            print(f"{k}: median {100 * np.median(v):.2f} cm, range {100 * v.min():.2f}-{100 * v.max():.2f} (n={len(v)})")


if __name__ == "__main__":
    main()
