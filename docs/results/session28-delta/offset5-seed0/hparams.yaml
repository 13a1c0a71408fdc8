model:
  _target_: tfa_lightning.lit.policy.LitPolicy
  name: tfa
  use_generator: true
  use_discriminator: true
  use_masks: true
  use_prior: true
  use_state: false
  blind: false
  command_film: true
  encoder_keypoints: true
  masked_rec: uniform
  masked_detach: false
  masked_gd: both
  augment_shift: 0
  where_shift: 8
  image_size: 64
  width: 16
  z_dim: 32
  lstm_hidden: 64
  mdn_components: 20
  norm: batch
  res_blocks: 0
  visual_frames: 2
  generator_command: false
  generator_broadcast: false
  z_dropout: 0.5
  mdn_sigma_min: 0.001
  loss_weights:
    real: 1.0
    fake: 1.0
    noise: 1.0
    gd: 0.1
    rec: 30.0
    rec_masked: 10.0
    prior: 0.0167
    motor: 1.0
    fea: 0.0
    where: 300.0
  kl_per_pixel: true
  optim:
    lr: 0.0003
    weight_decay: 1.0e-05
    betas:
    - 0.9
    - 0.999
    grad_clip: 5.0
    scheduler: cosine
  epochs: 20
  agent_context: 16
  sample_actions: false
  teacher:
    ckpt: /work/data/push_cpu/teachers/de8f69feee/teacher.ckpt
  task: push
  training_seed: 0
data_info:
  vocab_size: 21
  n_objects: 8
  n_colours: 5
  image_size: 64
  target_offset: 5
  joint_stats:
    mean:
    - -0.09876598875276212
    - 0.2728179225761776
    - -0.03495641131564322
    - -2.263610963265441
    - 0.021160931437523484
    - 2.535543711516597
    - 0.6334028668969127
    - 0.03097654005011633
    std:
    - 0.19620524297140435
    - 0.42733023443744983
    - 0.11248937965831059
    - 0.43446573750226897
    - 0.0870302336334634
    - 0.336601653128201
    - 0.25712177112150475
    - 0.14267491537831764
  targets: delta
  target_stats:
    mean:
    - 0.004721083347366662
    - 0.001040525850195111
    - 0.0018854526588964824
    - -0.003261749211429488
    - 3.2408520280048575e-05
    - 0.005566851016073167
    - 0.0066301203873822085
    - -0.03923696147161322
    std:
    - 0.11042306761544148
    - 0.23116092689174217
    - 0.06968737206543835
    - 0.17244918948959803
    - 0.057892027812663734
    - 0.19418849485477016
    - 0.13717175559082603
    - 0.16685546643073726
  commands:
  - push the black-and-white qr box from left to right
  - push the blue box from left to right
  - push the red bowl from left to right
  - push the white plate from left to right
