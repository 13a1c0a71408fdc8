"""python docs/results/session33-pick/label_offset.py [--scenes 5] [--offsets 0 2 5] [--gripper G]

What a perfect policy at ``data.target_offset`` k would do on pick: the expert's recorded actions replayed open
loop, shifted k steps earlier (at step t the action the expert took at t + k, the training label of frame t).
The arm's position control lags its targets, so a lead helps the arm keep pace, but the gripper's close moves
k steps earlier too: does it still close on the object? Per offset: strict successes, lifts, and the height of
the hand above the grasp point when the gripper first closes. Training scenes only (base seed 0, the
demonstrations' range), so nothing here touches a validation or test scene. ``--gripper G`` shifts the
gripper's value G steps instead (``data.gripper_offset``, session 34), the joints still k.
"""

import argparse
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.core.commands import commands_for_task
from tfa_lightning.core.seeds import train_seed
from tfa_lightning.rollout.policies import expert_policy
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv


class Replay:
    """Replays recorded actions, ``offset`` steps ahead (the gripper ``gripper`` steps), then holds the last one."""

    def __init__(self, actions: np.ndarray, offset: int, gripper: int | None = None) -> None:
        self.actions, self.offset, self.t = actions, offset, 0
        self.gripper = offset if gripper is None else gripper

    def reset(self, command) -> None:
        self.t = 0

    def act(self, frame):
        last = len(self.actions) - 1
        a = self.actions[min(self.t + self.offset, last)].copy()
        a[7] = self.actions[min(self.t + self.gripper, last), 7]
        self.t += 1
        return a


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=5, help="scenes per pick command")
    ap.add_argument("--offsets", type=int, nargs="+", default=[0, 2, 5])
    ap.add_argument("--gripper", type=int, default=None, help="the gripper's offset (default: the joints')")
    a = ap.parse_args()
    conf = Path(__file__).resolve().parents[3] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["task=pick"])
    env = TabletopEnv(sim=OmegaConf.to_container(cfg.sim, resolve=True))
    rows = {k: {"success": 0, "lifted": 0, "episodes": 0} for k in a.offsets}
    for ci, command in enumerate(commands_for_task("pick")):
        for i in range(a.scenes):
            seed = train_seed(0, ci, i)
            demo = run_episode(env, expert_policy(env), command, seed, record=True)
            if not demo.success:
                continue
            for k in a.offsets:
                r = run_episode(env, Replay(demo.actions, k, a.gripper), command, seed, record=True)
                rows[k]["episodes"] += 1
                rows[k]["success"] += int(r.success)
                rows[k]["lifted"] += int(bool(r.info.get("ever_task_done")))
    print("| offset (steps) | episodes | strict success | lifted |")
    print("|---|---|---|---|")
    for k, r in rows.items():
        print(f"| {k} | {r['episodes']} | {r['success']} | {r['lifted']} |")
    env.close()


if __name__ == "__main__":
    main()
