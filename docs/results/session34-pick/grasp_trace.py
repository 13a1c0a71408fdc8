"""Where the hand is when it closes the gripper on pick: the policy against the scripted expert, same scenes.

    python docs/results/session34-pick/grasp_trace.py RESULTS_JSON [--limit N] [--per-command K]

Reruns the pick episodes of RESULTS_JSON (benign protocol) with their checkpoint and the torch seed evaluate()
uses (the records come out the same), then the expert on the same scenes. A probe reads the true state at every
step and the gripper command the policy sent (action[7]: 1 open, 0 closed; CLOSED below 0.5). Per episode:
the closest the hand's centre came to the target in x, y while low (under LOW m above the table), the first
closing command's distance (x, y) and height, how often the gripper opened again after closing (session 35),
and whether the target was ever lifted. Prints one line per scene
and the medians: a policy that closes far from the target grasps air; one that never closes near it never tries.
"""

import argparse

import numpy as np
import torch

from tfa_lightning.core.commands import parse_command
from tfa_lightning.rollout.policies import rerun_policies
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.world import TABLE_Z

LOW = 0.08  # m above the table: the hand is down at the objects (the expert grasps at 1.2-6 cm)
CLOSED = 0.5  # gripper command below this: closing


class Probe:
    """Wraps a policy; records the hand's offset from the target and the gripper command at every act."""

    def __init__(self, policy, env) -> None:
        self.policy, self.world = policy, env.world
        self.needs_state = getattr(policy, "needs_state", False)

    def reset(self, command) -> None:
        self.rows: list[tuple[float, float, float]] = []  # (x-y distance to target, height above table, gripper)
        self.lifted = False
        self.policy.reset(command)

    def act(self, frame, **kw):
        w = self.world
        hand, target = w.ee_position(), w.position(w.target.uid)
        action = self.policy.act(frame, **kw)
        self.rows.append((float(np.linalg.norm(hand[:2] - target[:2])), float(hand[2] - TABLE_Z), float(action[7])))
        self.lifted |= bool(target[2] - TABLE_Z > 0.05)
        return action


def summary(rows) -> dict[str, float]:
    r = np.asarray(rows)
    low = r[r[:, 1] < LOW]
    closing = np.flatnonzero(r[:, 2] < CLOSED)
    first = r[closing[0]] if len(closing) else [np.nan] * 3
    return {"closest_low_cm": 100 * low[:, 0].min() if len(low) else np.nan,
            "close_dist_cm": 100 * first[0], "close_height_cm": 100 * first[1], "close_step": closing[0] if len(closing) else -1,
            "closed_steps": len(closing), "reopens": int(np.sum((r[1:, 2] >= CLOSED) & (r[:-1, 2] < CLOSED)))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--per-command", type=int, default=3)
    a = ap.parse_args()
    torch.set_num_threads(1)
    r, env, policy, expert = rerun_policies(a.results)
    policy, expert = Probe(policy, env), Probe(expert, env)
    eps, seen = [], {}
    for e in r["protocols"]["benign"]["episodes"]:
        if seen.get(e["command"], 0) < a.per_command:
            seen[e["command"]] = seen.get(e["command"], 0) + 1
            eps.append(e)
    keys = ["closest_low_cm", "close_dist_cm", "close_height_cm", "close_step", "closed_steps", "reopens"]
    header = ["command", "seed", "policy: success, failure", "same as record", *(f"policy {k}" for k in keys),
              "policy lifted", *(f"expert {k}" for k in keys[1:4])]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    out = {"policy": [], "expert": []}
    for ep in eps:
        seed = int(ep["seed"])
        torch.manual_seed(seed)
        res = run_episode(env, policy, parse_command(ep["command"]), seed)
        p = summary(policy.rows)
        p_lift = policy.lifted
        run_episode(env, expert, parse_command(ep["command"]), seed)
        x = summary(expert.rows)
        out["policy"].append(p)
        out["expert"].append(x)
        print(f"| {ep['command'].removeprefix('pick up the ')} | {seed} | {res.success}, {res.failure} | "
              f"{res.success == ep['success']} | " + " | ".join(f"{p[k]:.1f}" for k in keys) + f" | {p_lift} | "
              + " | ".join(f"{x[k]:.1f}" for k in keys[1:4]) + " |")
    env.close()
    print()
    for who, rows in out.items():
        for k in keys:
            v = np.asarray([row[k] for row in rows], dtype=float)
            n_never = int(np.sum(~np.isfinite(v) | (v < 0)))
            v = v[np.isfinite(v) & (v >= 0)]
            if len(v):
                print(f"{who} {k}: median {np.median(v):.1f}, range {v.min():.1f}-{v.max():.1f} (n={len(v)}; none: {n_never})")


if __name__ == "__main__":
    main()
