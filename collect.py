"""python collect.py task=push|pick|all episodes_per_command=N seed=S workers=W out=DIR [verify=full] [expert_noise.std=0.02]

Collects scripted-expert demonstrations into episode folders (see conf/collect.yaml); rerun on
an existing dataset, it completes it and re-collects damaged episodes.
"""

import hydra
from omegaconf import DictConfig, OmegaConf


@hydra.main(version_base="1.3", config_path="conf", config_name="collect")
def main(cfg: DictConfig) -> dict:
    from tfa_lightning.rollout.collect import collect_dataset

    return collect_dataset(out=cfg.out, task=cfg.task.name, episodes_per_command=cfg.episodes_per_command, seed=cfg.seed,
                           workers=cfg.workers, sim=OmegaConf.to_container(cfg.sim, resolve=True),
                           progress=cfg.progress, overwrite=cfg.overwrite, verify=cfg.verify,
                           expert_noise=OmegaConf.to_container(cfg.expert_noise, resolve=True))


if __name__ == "__main__":
    main()
