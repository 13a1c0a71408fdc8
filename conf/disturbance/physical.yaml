# Physical disturbances, at the paper's moments (trigger: state, only while the episode is going well).
# Pick: (a) shift the target 5-15 cm as the gripper is about to close on it, (b) take it from the gripper
# after a successful grasp. Push (beyond the paper): slide the target aside, or back and aside, mid-push.
# One kind per episode, among those of its task.
kinds: [shift, take, slide]
trigger: state             # take strikes a lifted target: it has no step trigger
pick_one: true
max_fires: 1
steps: [5, 35]             # used by trigger=step (shift and slide)
shift_range: [0.05, 0.15]  # m
slide_range: [0.03, 0.08]  # m back against the push (a back_aside slide; every slide also takes it off the path)
