# Visual disturbances (push and pick): waving hands (sometimes one covers the whole top part of the
# frame), a gorilla cutout standing or walking, or a hand that passes over the target and hides it.
# Ghost bodies: they never touch the physics. One kind per episode, in view up to twice.
kinds: [hands, gorilla, occlude]
trigger: step              # step: at a step drawn from the seed, whatever the policy does (unconditional);
                           # state: the paper's rule, only while the episode is going well (sim/disturbances.py)
pick_one: true
max_fires: 2               # per episode; the next one comes gap steps after the last has left
steps: [5, 35]             # the first strike's step, drawn per episode (the task is underway then)
gap: [5, 15]
hands: [1, 2]              # how many hands
duration: [15, 30]         # steps in view (the gorilla stays twice as long)
cover_probability: 0.3     # a big forearm over the whole top part of the frame
move_probability: 0.5      # hands walk to a second place; the gorilla walks across the table
occlude_steps: [6, 12]     # steps the occluding hand stays over the target
