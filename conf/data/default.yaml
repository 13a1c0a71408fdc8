# The episode dataset and how train.py collects it when missing; train.py builds the DataModule as
# hydra.utils.instantiate(<this config>, mode=frames|windows, ...) (the teacher sets its own batch size
# and frame subsample). One dataset per task and scale, shared by all runs: ${data_root}/<task>_<scale>.
_target_: tfa_lightning.lit.datamodule.EpisodeDataModule
root: ${data_root}/${task.name}_${scale.name}
batch_size: ${scale.batch_size}
window: ${scale.window}          # policy windows: steps per window
subsample: ${scale.subsample}    # take every n-th recorded (10 Hz) step
target_offset: ${experiment.data.target_offset}   # experiment: the policy learns the expert's joint target
                                                  # this many steps on (1: the next)
gripper_offset: ${experiment.data.gripper_offset}  # experiment, beyond the paper: the gripper's target this many steps on (null: as far as the
                                 # joints'); the close then follows the frames of the hand at the object, not 0.5 s
                                 # before (pick: docs/results/session34-pick/)
targets: ${experiment.data.targets}   # experiment, beyond the paper: absolute (the paper: the joint target) |
                                      # delta (the target minus the joints measured at the frame; at run time
                                      # the agent adds the measured joints back: lit/policy.py, rollout/agent.py)
window_stride: ${experiment.data.window_stride}   # experiment: training windows start every n steps (null: tiles)
num_workers: 0                   # DataLoader workers (0 or 1 on 2 cores)
pin_memory: false
in_memory: ${scale.data_in_memory}  # decode every frame once at setup instead of on access: the same batches,
                                    # 65-75 -> 23-25 ms a batch of 16 windows at scale=cpu (session 12)
# Collection (collect_dataset) when the dataset does not exist yet; the DataModule only names
# the collect.py command for a missing dataset with them.
episodes_per_command: ${scale.episodes_per_command}
collect_workers: 2
collect_seed: 0
expert_noise:                    # experiment: DART demonstrations (std 0 = off; cpu: 2 cm; paper, tiny: off)
  std: ${experiment.data.expert_noise.std}
  corr: ${experiment.data.expert_noise.corr}
  miss: ${experiment.data.expert_noise.miss}  # pick: the share of first grasps made beside the object, then made again
dagger: []                       # beyond the paper: DAgger folders (python dagger.py ckpt=... out=DIR) whose
                                 # episodes, a policy's own with the expert's labels, join the train split
