# With TFA (the paper's model): VAE-GAN + motor, masked branch from the teacher's attention.
defaults:
  - _policy_base
  - _self_
name: tfa
loss_weights:
  # experiment, beyond the paper: L_where, z -> the centroid of the teacher's mask, a second way (after m')
  # by which the teacher's attention teaches E where the named object is (lit/policy.py where_loss)
  where: ${experiment.policy.where_weight}
teacher:
  ckpt: null   # a teacher checkpoint; null: train.py trains one first on the same data
  oracle: false  # true (a diagnostic, beyond the paper): masks from the target's recorded pixels, no teacher
