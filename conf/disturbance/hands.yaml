# Only the waving hands.
defaults:
  - visual
  - _self_
kinds: [hands]
