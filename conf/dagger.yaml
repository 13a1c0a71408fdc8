# python dagger.py ckpt=PATH out=DIR [episodes_per_command=N] [seed=S] [workers=W]
# DAgger (rollout/dagger.py): the policy in ckpt acts on new training scenes, the scripted expert's
# path labels what it would do from each state (sim/dagger.py); every episode is kept. Train on the
# demonstrations and these together: python train.py ... data.dagger=[DIR]. Push only.
defaults:
  - scale: cpu       # the image size (sim.image_size: ${scale.image_size}); use the checkpoint's scale
  - task: push
  - sim: default
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

ckpt: ???                    # the policy to roll out (train.py writes them under <run>/checkpoints/)
out: ???                     # a new dataset folder (a rerun of the same command completes it)
episodes_per_command: 20
seed: 1                      # base seed of the scenes (core.seeds.train_seed): not data.collect_seed (0), so
                             # the scenes are new to the policy; training range, never a validation or test scene
workers: 2
action: null                 # how the policy's action is read from the MDN (null: as trained; eval.py's action=)
lookahead: 1.5               # the expert's label: the point of its path this many of its own steps ahead
overwrite: false             # replace an existing DAgger dataset made with other settings
progress: true

hydra:
  output_subdir: null
  run:
    dir: .
