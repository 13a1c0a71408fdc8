# The paper's method settings (REFERENCE.md): the authors' optimiser, loss weights and nets.
# Read by the four policies only (conf/model/_policy_base.yaml, conf/data/default.yaml), but
# data.expert_noise, which makes the dataset (collect.py reads it too);
# picked by default at scale=paper (train.yaml: experiment: ${scale}).
name: paper
policy:
  lr: 1.0e-4              # Adam, E/G/motor and D
  scheduler: none         # constant learning rate
  rec_weight: 1.0         # L_rec
  rec_masked: 1.0         # weight of ||m' - m||^2 inside L_rec (the paper's: 1)
  masked_rec: uniform     # ||m' - m||^2 weights every pixel alike
  masked_detach: false    # m' trains E too (true: G alone; conf/model/_policy_base.yaml)
  masked_gd: both        # D's masked head in L_GD trains E and G (encoder: E alone; conf/model/_policy_base.yaml)
  command_film: false     # the command joins E by concatenation only
  encoder_keypoints: false  # E's heads read the flattened map only
  where_weight: 0.0       # no L_where
  where_shift: 0
  augment_shift: 0        # no augmentation
  generator_command: true # I_c concatenated midway in G, as the authors' code
  generator_broadcast: false # the paper: a linear map from z, then deconvolutions
  gd_weight: 1.0          # L_G = L_GD + L_rec + L_prior + L_motor, as written
  visual_frames: null     # G and D see every frame of a window
  res_blocks: 1           # residual blocks after each deep stage of E and D
  action: mode            # run time: the mean of the most probable MDN component
data:
  target_offset: 1        # the next joint angles (the paper's target)
  targets: absolute       # the joint angles themselves (the paper's)
  window_stride: null     # training windows tile the episodes
  gripper_offset: null     # the gripper as far on as the joints (cpu: per task)
  expert_noise:           # clean demonstrations (the paper's); cpu: DART
    std: 0.0
    corr: 0.9
    miss: 0.0             # pick: the share of demonstrations whose first grasp misses, then reopens (sim/expert.py)
