"""How far DART's noise takes the expert off its path, and whether it still succeeds (session 26).

    python docs/results/session26-dart/noise_probe.py N CORR STD [STD ...]

runs the scripted expert with ``noise={"std": STD, "corr": CORR}`` on N train-range scenes of each push
command (collection base seed 7, not a dataset's) and prints its strict success, its failures, and the
median over episodes of the largest gap between a measured joint and the recorded (clean) target of the
step before. STD 0 is the clean expert.
"""

import sys
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.core.seeds import train_seed
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert


def main(n: int, corr: float, stds: list[float]) -> None:
    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[3] / "conf"), version_base="1.3"):
        cfg = compose(config_name="collect", overrides=["task=push"])
    env = TabletopEnv(sim=OmegaConf.to_container(cfg.sim, resolve=True), disturbance=None)
    for std in stds:
        wins, gaps, fails = 0, [], {}
        for c in commands_for_task("push"):
            for a in range(n):
                expert = ScriptedExpert(env, noise=None if std == 0 else {"std": std, "corr": corr})
                r = run_episode(env, expert, c, train_seed(7, COMMANDS.index(c), a), record=True)
                wins += r.success
                if not r.success:
                    fails[r.failure] = fails.get(r.failure, 0) + 1
                gaps.append(np.abs(r.states[1:, :7] - r.actions[:-1, :7]).max())
        print(f"std {std} corr {corr}: success {wins}/{4 * n}, failures {fails}, "
              f"max |state - label| median {np.median(gaps):.3f} rad", flush=True)
    env.close()


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]), [float(x) for x in sys.argv[3:]])
