# w/o TFA (Rahmatizadeh et al. 2018): VAE-GAN + motor with all loss terms, no teacher, masks or masked heads.
defaults:
  - _policy_base
  - _self_
name: wo_tfa
use_masks: false
