# The paper's physical disturbances (pick tasks): (a) shift the target as the gripper closes,
# (b) take it from the gripper after a successful grasp. One kind per episode.
kinds: [shift, take]
pick_one: true
max_fires: 1
shift_range: [0.05, 0.15]   # m
