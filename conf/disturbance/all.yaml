# One of the four disturbances per episode (physical ones only on pick tasks).
defaults:
  - physical
  - visual
  - _self_
kinds: [shift, take, hands, gorilla]
