# Only the gorilla cutout.
defaults:
  - visual
  - _self_
kinds: [gorilla]
