# One of the disturbances of its task per episode (pick: shift, take or a visual one; push: slide or a
# visual one), at the paper's moments (take has no step trigger).
defaults:
  - physical
  - visual
  - _self_
kinds: [shift, take, slide, hands, gorilla, occlude]
trigger: state
max_fires: 1
