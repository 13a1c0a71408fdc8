# The paper's visual disturbances: waving hands (sometimes covering the top of the frame) or a
# gorilla cutout. Ghost bodies: they never touch the physics. One kind per episode.
kinds: [hands, gorilla]
pick_one: true
max_fires: 1
fire_probability: 0.5      # per step while the trigger (gripper at the target) holds
hands: [1, 2]              # how many hands
duration: [15, 30]         # steps in view (the gorilla stays twice as long)
cover_probability: 0.3     # a big hand over the top part of the frame
move_probability: 0.5      # the gorilla walks across instead of standing
