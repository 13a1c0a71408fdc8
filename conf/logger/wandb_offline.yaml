# CSV always; wandb offline (no account needed: `wandb sync` the run folder later).
# train.py keeps the wandb run id in <run folder>/wandb_id.txt and passes it (id=...), so
# ckpt_path=last continues the same wandb run.
csv:
  _target_: tfa_lightning.lit.loggers.ContinuingCSVLogger   # CSVLogger that ckpt_path=last continues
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
