# The default: trains on 2 CPU cores in well under an hour.
name: cpu
image_size: 64
episodes_per_command: 60   # demonstrations per command collected for this scale
width: 16                  # base conv width of encoder / generator / discriminator
z_dim: 32                  # primary latent size d_z
lstm_hidden: 64
mdn_components: 20
window: 16                 # policy training window (steps)
subsample: 1               # frames subsampled from the 10 Hz recording (1: the agent's own rate)
batch_size: 16
policy_epochs: 20
teacher_epochs: 5          # the attention "clicks" in epoch 1 and is settled by epoch 3
eval_episodes: 20          # closed-loop episodes per command in the final evaluation
policy_lr: 3.0e-4          # fewer updates fit the CPU budget than the authors' 1e-4 assumes
gd_weight: 0.1             # L_GD weight: D wins early at this size; the saturated L_GD (~30) then gives E
                           # more gradient than L_motor (50 : 40); at 0.1 the motor term leads (docs/STATUS.md)
policy_scheduler: cosine   # decay to 0 over policy_epochs: the last epochs settle instead of jumping
visual_frames: 2           # frames per window that G and D see (E and the motor see all)
res_blocks: 0              # residual blocks in E and D (the paper's nets have them; 1 at scale=paper)
rollout_every: 5          # closed-loop rollouts (and best-checkpoint choice) every N epochs
rollout_episodes: 8       # per command in each rollout check (4 x 4 were too few to pick the best epoch)
target_offset: 5          # learn the target 0.5 s ahead: next-step targets let the policy stall
window_stride: 4          # overlapping training windows (4x the windows of tiling)
