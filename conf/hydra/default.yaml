# A run's folder is named after its config, so `ckpt_path=last` finds the killed run's
# checkpoints with the same command; train.py refuses to reuse a folder that holds a
# finished run unless told (nothing is overwritten silently).
run:
  dir: outputs/${name}
sweep:
  dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.override_dirname}
job:
  chdir: false
  config:
    override_dirname:
      exclude_keys: [ckpt_path]
