# For tests and smoke runs at scale=tiny (picked with it by default): the paper's settings,
# except targets 2 steps on, so every test run goes through a target offset other than 1.
name: tiny
policy:
  lr: 1.0e-4
  scheduler: none
  rec_weight: 1.0         # L_rec
  rec_masked: 1.0         # weight of ||m' - m||^2 inside L_rec (the paper's: 1)
  masked_rec: uniform
  masked_detach: false
  masked_gd: both
  command_film: false
  encoder_keypoints: false
  where_weight: 0.0
  where_shift: 0
  augment_shift: 0
  generator_command: true # I_c concatenated midway in G, as the authors' code
  generator_broadcast: false
  gd_weight: 1.0
  visual_frames: null
  res_blocks: 1
  action: mode
data:
  target_offset: 2
  targets: absolute
  window_stride: null
  gripper_offset: null     # the gripper as far on as the joints (cpu: per task)
  expert_noise:           # clean demonstrations (the paper's); cpu: DART
    std: 0.0
    corr: 0.9
    miss: 0.0             # pick: the share of demonstrations whose first grasp misses, then reopens (sim/expert.py)
