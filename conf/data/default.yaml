# The episode dataset (tfa_lightning.lit.datamodule.EpisodeDataModule) and how train.py collects it when missing.
# One dataset per task and scale, shared by all runs: ${data_root}/<task>_<scale>.
root: ${data_root}/${task.name}_${scale.name}
batch_size: ${scale.batch_size}
window: ${scale.window}          # policy windows: steps per window
subsample: ${scale.subsample}    # take every n-th recorded (10 Hz) step
target_offset: ${scale.target_offset}   # the policy learns the expert's joint target this many steps on (1: next)
window_stride: ${scale.window_stride}   # training windows start every n steps (null: tiles, no overlap)
num_workers: 0                   # DataLoader workers (0 or 1 on 2 cores)
pin_memory: false
in_memory: false                 # decode every frame once at setup instead of on access
# Collection (collect_dataset) when the dataset does not exist yet
episodes_per_command: ${scale.episodes_per_command}
collect_workers: 2
collect_seed: 0
