# Traditional VAE: no discriminator (L_rec + L_prior + L_motor), with the masked branch.
defaults:
  - _policy_base
  - _self_
name: vae
use_discriminator: false
teacher:
  ckpt: null   # a teacher checkpoint; null: train.py trains one first on the same data
  oracle: false  # true (a diagnostic, beyond the paper): masks from the target's recorded pixels, no teacher
