# The authors' sizes (REFERENCE.md): for GPUs. Sizes and counts only; the method's settings
# are conf/experiment/paper.yaml (chosen with this scale by default).
name: paper
image_size: 128
episodes_per_command: 150
width: 128
z_dim: 64
lstm_hidden: 64
mdn_components: 20
window: 4
subsample: 2
batch_size: 64
policy_epochs: 200
teacher_epochs: 30
eval_episodes: 50
rollout_every: 10
rollout_episodes: 4
data_in_memory: false  # 150 demos per command at 128 x 128 would hold several GB: decode on access
