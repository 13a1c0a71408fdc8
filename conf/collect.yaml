# python collect.py task=push|pick|all episodes_per_command=N seed=S workers=W out=DIR
# Expert demonstrations into episode folders (docs/ARCHITECTURE.md, "Episode folders").
# Rerunning the same command resumes a killed collection and re-collects damaged episodes (from
# their own seeds); other settings on an existing dataset are refused unless overwrite=true.
defaults:
  - scale: cpu       # sets the image size (sim.image_size: ${scale.image_size})
  - experiment: ${scale}   # the dataset's DART setting (experiment.data.expert_noise), as train.py's
  - task: push       # push | pick | all (conf/task/, as in train.yaml)
  - sim: default
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

episodes_per_command: ${scale.episodes_per_command}  # the scale's (cpu 60; scale=paper: the paper's 150), what train.py expects
seed: 0                      # base collection seed (tfa_lightning.core.seeds.train_seed)
workers: 2                   # worker processes, one env each
data_root: ${oc.env:TFA_DATA_ROOT,${hydra:runtime.cwd}/data}
out: ${data_root}/${task.name}_${scale.name}   # where train.py looks (conf/data/default.yaml)
overwrite: false             # replace an existing dataset made with other settings
# DART (sim/dart.py): the expert's hand pushed off its plan across the table while it acts (an
# Ornstein-Uhlenbeck offset, stationary spread std metres, per-step correlation corr), its clean targets recorded.
# The experiment's, as train.py's (cpu: std 0.02; paper, tiny: 0, clean demonstrations, the paper's);
# expert_noise.std=0 collects clean ones at any scale.
expert_noise:
  std: ${experiment.data.expert_noise.std}     # m
  corr: ${experiment.data.expert_noise.corr}
  miss: ${experiment.data.expert_noise.miss}   # pick: the share of first grasps made beside the object, then made again
verify: quick                # existing episodes: quick (files, PNG headers and ends, array shapes) | full (decode every frame)
progress: true

hydra:
  output_subdir: null        # no .hydra/ config copies: the dataset's manifest records the settings
  run:
    dir: .
