csv:
  _target_: tfa_lightning.lit.loggers.ContinuingCSVLogger   # CSVLogger that ckpt_path=last continues
  save_dir: ${hydra:runtime.output_dir}
  name: csv
  version: ""
