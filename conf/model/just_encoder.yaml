# Just Encoder: E + motor trained by the motor loss only (no G, no D, no prior).
defaults:
  - _policy_base
  - _self_
name: just_encoder
use_generator: false
use_discriminator: false
use_masks: false
use_prior: false
