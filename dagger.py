"""python dagger.py ckpt=PATH out=DIR [episodes_per_command=N] [seed=S] [workers=W]

DAgger episodes: the policy acts on new training scenes, the scripted expert's labels are recorded
(see conf/dagger.yaml); then ``python train.py ... data.dagger=[DIR]`` trains on both.
"""

import hydra
from omegaconf import DictConfig, OmegaConf


@hydra.main(version_base="1.3", config_path="conf", config_name="dagger")
def main(cfg: DictConfig) -> dict:
    from tfa_lightning.rollout.dagger import collect_dagger

    return collect_dagger(ckpt=hydra.utils.to_absolute_path(cfg.ckpt), out=hydra.utils.to_absolute_path(cfg.out),
                          task=cfg.task.name, episodes_per_command=cfg.episodes_per_command, seed=cfg.seed,
                          workers=cfg.workers, sim=OmegaConf.to_container(cfg.sim, resolve=True),
                          action=cfg.action, lookahead=cfg.lookahead, overwrite=cfg.overwrite, progress=cfg.progress)


if __name__ == "__main__":
    main()
