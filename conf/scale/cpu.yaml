# The default: trains on 2 CPU cores in well under an hour. Sizes and counts only; the method's
# settings tuned for these sizes are conf/experiment/cpu.yaml (chosen with this scale by default).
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
teacher_epochs: 5          # the attention "clicks" in epoch 1; push's white plate comes last and was still rising at
                           # epoch 4 at all 8 seeds, clean or DART (session 29, docs/results/session29-teachers/)
eval_episodes: 20          # closed-loop episodes per command in the final evaluation
rollout_every: 10          # closed-loop rollouts (and best-checkpoint choice) every N epochs, and at the last:
                           # epochs 9 and 19 (every 5 cost 2 more checks, ~1.7 min; the best was epoch 19 in both
                           # main-job runs, sessions 12 and 13)
rollout_episodes: 8        # per command in each rollout check (4 x 4 were too few to pick the best epoch)
data_in_memory: true  # the DataModule holds the decoded frames (~0.25 GB for push): no PNG decoding in the training loop
