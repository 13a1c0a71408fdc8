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
  target_offset: 1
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
    - 0.003034819034654638
    - -0.0026586799211627717
    - 0.0001607225009992939
    - -0.005263428003366921
    - -0.0007524314740399795
    - 0.003876168171403151
    - 0.003718855433687876
    - -0.01652084284299375
    std:
    - 0.03816788764466519
    - 0.060135311202853266
    - 0.01852338238648607
    - 0.06916570496893351
    - 0.022549023805038166
    - 0.05586657709095486
    - 0.0455233933522027
    - 0.06350710423496424
  commands:
  - push the black-and-white qr box from left to right
  - push the blue box from left to right
  - push the red bowl from left to right
  - push the white plate from left to right
