# CSV always; wandb offline (no account needed: `wandb sync` the run folder later).
csv:
  _target_: lightning.pytorch.loggers.CSVLogger
  save_dir: ${hydra:runtime.output_dir}
  name: csv
  version: ""
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: tfa-lightning
  name: ${name}
  save_dir: ${hydra:runtime.output_dir}
  offline: true
  log_model: false
  group: ${task.name}-${scale.name}
  tags: ["${model.name}", "${task.name}", "${scale.name}"]
