"""Train a model: ``python train.py model=tfa task=push`` (data, teacher, policy, evaluation).

Every experiment is a config (conf/); this file only composes, runs and cleans up.
"""

import hydra
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    from tfa_lightning.pipeline import run_folder_guard, train

    try:
        with run_folder_guard():  # a run that fails before writing anything leaves no outputs/<name>/
            summary = train(cfg)
    finally:
        # One failed or finished multirun job must not leave wandb open for the next.
        import wandb

        if wandb.run is not None:
            wandb.finish()
    ev = summary.get("evaluation") or {}
    return ev.get("success")  # the value a Hydra sweeper optimises


if __name__ == "__main__":
    main()
