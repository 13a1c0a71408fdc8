# With TFA (the paper's model): VAE-GAN + motor, masked branch from the teacher's attention.
defaults:
  - _policy_base
  - _self_
name: tfa
teacher:
  ckpt: null   # a teacher checkpoint; null: train.py trains one first on the same data
