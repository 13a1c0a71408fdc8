# The method's settings of the cpu experiment: the paper's method, tuned for scale=cpu's
# sizes and budget (docs/STATUS.md). Every key is read by the four policies only
# (conf/model/_policy_base.yaml, and conf/data/default.yaml for their training windows),
# but data.expert_noise, which makes the dataset (collect.py reads it too); the teacher reads
# none. train.yaml picks the experiment named like the scale
# (experiment: ${scale}); experiment=paper at scale=cpu runs the paper's settings at cpu sizes.
name: cpu
policy:
  lr: 3.0e-4              # Adam, E/G/motor and D: fewer updates fit the CPU budget than the authors' 1e-4 assumes
  scheduler: cosine       # decay to 0 over the policy epochs: the last epochs settle instead of jumping
  # G must rebuild x and m, not fool D (docs/results/session6-policy/): L_rec is a per-pixel mean (~0.05),
  # L_GD at 0.1 saturates near 30 x 0.1, so at weight 1 G drew textures that fool D (x' PSNR 14 dB,
  # below a mean frame's 17). At 30 x' follows the arm from epoch 0; TFA's validation rollouts went
  # 6 -> 13 of 32 at epoch 9 for seed 0 (with the two settings below), but seed 1 reached only 5.
  rec_weight: 30.0        # L_rec weight (paper: 1)
  rec_masked: 10.0        # ||m' - m||^2 inside L_rec (paper: 1): the target covers ~0.4% of a 64 x 64 frame
  masked_rec: uniform     # ||m' - m||^2 weights every pixel alike (target: lit/policy.py masked_rec_loss)
  masked_detach: false    # m' trains E too (true: G alone; conf/model/_policy_base.yaml)
  masked_gd: both        # D's masked head in L_GD trains E and G (encoder: E alone; conf/model/_policy_base.yaml)
  # Where the named object is (docs/results/session10-where/; all beyond the paper): with 216 train
  # scenes, E fitted the train scenes' positions and missed new ones (z at home: probe R^2 -0.24).
  command_film: true      # FiLM: the command switches E's detectors on and off (models/encoder.py)
  encoder_keypoints: true # spatial softmax keypoints into E's heads (models/encoder.py)
  where_weight: 300.0     # TFA's L_where: z -> the teacher's mask centroid (conf/model/tfa.yaml)
  where_shift: 8          # L_where on copies of the frames shifted with their masks (lit/policy.py _where)
  augment_shift: 0        # random shift of training windows in px (models/augment.py); 4 hurt push (session 9)
  generator_command: false  # G draws from z alone (paper's code: I_c midway in G), so z, not G, must
                            # carry which object m' holds: the masked branch then makes E read the command
  generator_broadcast: false  # G from z tiled with coordinates (models/generator.py); not yet tried on push
  gd_weight: 0.1          # L_GD weight: D wins early at this size; the saturated L_GD (~30) then gives E
                          # more gradient than L_motor (50 : 40); at 0.1 the motor term leads (docs/STATUS.md)
  visual_frames: 2        # frames per window that G and D see (E and the motor see all)
  res_blocks: 0           # residual blocks after each deep stage of E and D (the paper's nets have 1)
  action: mode            # run time: the mean of the most probable MDN component (the paper's)
data:
  target_offset: 5        # learn the expert's joint target 0.5 s ahead: next-step targets let the policy stall
  targets: absolute       # the motor net predicts the joint target (delta: the target minus the measured joints)
  window_stride: 4        # overlapping training windows (4x the windows of tiling)
  gripper_offset: ${task.gripper_offset}  # the gripper's own look-ahead, per task (conf/task; pick: 3, the close
                                          # 0.2 s on while the joints look 0.4 s: session 34's validation)
  # DART demonstrations (sim/dart.py; beyond the paper): the expert's hand pushed off its plan by a drifting
  # planar offset while it acts, its clean targets recorded. The dataset every run of this task and scale
  # shares (collect.py and train.py both read it). TFA on push: 54.4 against 39.4% strict on clean data
  # (two seeds each, paired p = 0.0079, docs/results/session26-dart/); 0.03 fails half the expert's attempts.
  expert_noise:
    std: 0.02             # m (0: off, clean demonstrations, the paper's)
    corr: 0.9             # per-step correlation of the offset
    miss: 0.0             # pick: the share of demonstrations whose first grasp misses, then reopens (sim/expert.py)
