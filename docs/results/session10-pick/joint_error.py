"""Which joint a policy gets wrong: the squared error of the MDN's mode against the expert's targets on
the validation windows, per joint (rad^2; the gripper in [0, 1]). The figure the policy logs as
val/action_mse is the mean of these eight.

    python docs/results/session10-pick/joint_error.py DATASET MASK_DIR CKPT [CKPT ...]

The validation windows are built as the first checkpoint was trained (``lit.datamodule.policy_windows``: its
context and target offset); a checkpoint trained on other windows is refused.
"""

import argparse

import torch

from tfa_lightning.lit.datamodule import policy_windows
from tfa_lightning.lit.policy import load_policy

JOINTS = [f"joint {i + 1}" for i in range(7)] + ["gripper"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("mask_dir")
    ap.add_argument("ckpts", nargs="+")
    a = ap.parse_args()
    torch.set_num_threads(1)
    policies = {path: load_policy(path).eval() for path in a.ckpts}
    windows = {p: (int(m.hparams["model"]["agent_context"]), int(m.hparams["data_info"]["target_offset"]))
               for p, m in policies.items()}
    first = a.ckpts[0]
    for path, got in windows.items():
        if got != windows[first]:
            raise SystemExit(f"{path}: trained on windows of {got[0]} steps, targets {got[1]} on, but {first} on "
                             f"{windows[first][0]} and {windows[first][1]}; compare checkpoints of one window setting")
    dm = policy_windows(dict(policies[first].hparams), a.dataset, a.mask_dir)
    print("| checkpoint | " + " | ".join(JOINTS) + " | mean |")
    print("|---" * (len(JOINTS) + 2) + "|")
    for path, policy in policies.items():
        total, n = torch.zeros(8), 0
        for batch in dm.val_dataloader():
            with torch.no_grad():
                params = policy.motor_params(batch["frames"], batch["bow"], batch)
                err = (policy.denormalise_target(params.mode()) - policy.denormalise_target(batch["targets"])).pow(2)
            total, n = total + err.sum((0, 1)), n + err.shape[0] * err.shape[1]
        per = total / n
        print(f"| {path} | " + " | ".join(f"{float(v):.4f}" for v in per) + f" | {float(per.mean()):.4f} |")


if __name__ == "__main__":
    main()
