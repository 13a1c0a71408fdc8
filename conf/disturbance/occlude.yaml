# Only the hand that passes over the target, hiding it for several steps.
defaults:
  - visual
  - _self_
kinds: [occlude]
