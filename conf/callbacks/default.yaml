# train.py instantiates every entry that has a _target_ (hydra.utils.instantiate).
# Rollouts off: python train.py ~callbacks.rollout ~callbacks.best_checkpoint
rollout:
  _target_: tfa_lightning.rollout.callback.RolloutCallback
  every_n_epochs: ${scale.rollout_every}
  episodes_per_command: ${scale.rollout_episodes}  # per command of the task, on validation seeds (core.seeds)
  task: ${task.name}
  commands: ${task.commands}
  sim: ${sim}
  disturbance: null              # benign rollouts; eval.py runs the disturbance protocols
  workers: 2
  n_videos: 2
  start_seed: 0
  out_dir: ${hydra:runtime.output_dir}/rollouts
# The policy that acts best, judged on the same epochs as the rollouts.
best_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${hydra:runtime.output_dir}/checkpoints
  filename: best-epoch{epoch:03d}-success{rollout/success:.3f}
  auto_insert_metric_name: false
  monitor: rollout/success
  mode: max
  save_top_k: 1
  every_n_epochs: ${callbacks.rollout.every_n_epochs}
  save_on_train_epoch_end: true  # the rollout callback logs in on_train_epoch_end
# Every epoch, for ckpt_path=last.
last_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${hydra:runtime.output_dir}/checkpoints
  filename: epoch{epoch:03d}
  auto_insert_metric_name: false
  monitor: null
  save_top_k: 1
  save_last: true
  every_n_epochs: 1
  save_on_train_epoch_end: true
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
