# For tests and smoke runs: minutes on a laptop, results meaningless. Sizes and counts only;
# the method's settings are conf/experiment/tiny.yaml (chosen with this scale by default).
name: tiny
image_size: 32
episodes_per_command: 2
width: 8
z_dim: 8
lstm_hidden: 16
mdn_components: 4
window: 4
subsample: 2
batch_size: 4
policy_epochs: 1
teacher_epochs: 1
eval_episodes: 1
rollout_every: 1
rollout_episodes: 1
data_in_memory: true  # as at scale=cpu
