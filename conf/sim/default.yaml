# The simulated tabletop: keyword arguments of tfa_lightning.sim.world.TabletopWorld.
image_size: ${scale.image_size}
renderer: tiny          # tiny | egl (egl falls back to tiny with a warning; episodes record the one used)
gui: false              # true opens the PyBullet GUI (needs a display)
control_hz: 10          # policy / recording rate
physics_hz: 240         # physics substeps per second (a multiple of control_hz)
max_steps: 200          # rollout step limit (20 s); the expert needs at most about 70 steps
n_distractors: [1, 3]   # other vocabulary objects per scene, inclusive range
push_crowding: 0.75     # push: share of scenes with 1 or 2 other push objects in the start strip (a clear
                        # path each, other depths): only the command tells which to push
lookalike: 0.5          # share of scenes given a same-colour partner (red bowl / red bubbles, ...) of a
                        # candidate object: colour alone does not tell the target (world.py)
home_tolerance: 0.05    # m: end effector this close to its start position counts as "home"
grasp_assist: false     # false: real friction grasps; true: a fixed constraint once both fingers pinch (world.py)
factors: []            # held-out scene factors (evaluation only): light | table | camera | distractors (sim/factors.py)
