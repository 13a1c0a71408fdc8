# Shared defaults of the four policies (Table 1); each of tfa/vae/wo_tfa/just_encoder
# pulls this in and flips the switches. Read by tfa_lightning.lit.policy.LitPolicy.
name: ???
needs_teacher: ???          # train.py needs the teacher's masks (batch["masks"]) for this model
# Which parts of the one module are on (never copies of it):
use_generator: true         # G(z) -> x' (, m'); off = Just Encoder (E + motor)
use_discriminator: true     # D and the adversarial terms (L_real, L_fake, L_noise, L_GD, L_fea)
use_masks: true             # the masked branch: m' from G, D's masked head, m in L_rec (needs the teacher)
use_prior: true             # L_prior and a sampled z; off: z = mu
use_state: false            # feed the normalised joint state to the motor net (the paper's policy does not)
# Sizes (REFERENCE.md, scaled by the scale group)
image_size: ${scale.image_size}
width: ${scale.width}
z_dim: ${scale.z_dim}
lstm_hidden: ${scale.lstm_hidden}
mdn_components: ${scale.mdn_components}
norm: batch                 # batch (paper) | group (for tiny batches)
res_blocks: ${oc.select:scale.res_blocks,1}        # residual blocks after each deep stage of E and D
# Frames per window that G and D see (L_rec, L_D, L_GD, L_fea); E and the motor see all.
# null = all (the paper); a few cut G/D cost by T/visual_frames (an unbiased estimate of the same losses).
visual_frames: ${oc.select:scale.visual_frames,null}
generator_command: true     # I_c concatenated midway in G, as the authors' code
z_dropout: 0.5
mdn_sigma_min: 1.0e-3       # floor on MDN sigma (normalised joint units)
# L_D = real*L_real + fake*L_fake + noise*L_noise ; L_G = gd*L_GD + rec*L_rec + prior*L_prior + motor*L_motor + fea*L_fea
loss_weights:
  real: 1.0
  fake: 1.0
  noise: 1.0
  gd: ${oc.select:scale.gd_weight,1.0}   # the cpu scale lowers it: see conf/scale/cpu.yaml
  rec: 1.0
  prior: 0.0167             # 1/60: with kl_per_pixel this is the authors' KL / (H*W*3*60)
  motor: 1.0
  fea: 0.0                  # feature matching on f_D: available, off as in the paper's L_G
kl_per_pixel: true          # KL divided by 3*H*W, the scale of the per-pixel L_rec (authors' code)
optim:
  # 1e-4 is the authors'; a scale may set policy_lr (see the report: 3e-4 suits the cpu budget)
  lr: ${oc.select:scale.policy_lr,1.0e-4}
  weight_decay: 1.0e-5
  betas: [0.9, 0.999]       # final code; the baseline used beta1 = 0.5
  grad_clip: 5.0            # max grad norm of each part (D, E, G, motor) per step (LitPolicy clips itself)
  scheduler: ${oc.select:scale.policy_scheduler,none}  # none | cosine (per epoch, over `epochs`)
epochs: ${scale.policy_epochs}
# Run time: the motor net re-reads the last agent_context latents from a zero LSTM state each
# step, as in training windows (null: carry the LSTM state through the episode, as the paper).
agent_context: ${scale.window}
sample_actions: false       # run time: mean of the most probable component (false) or a draw (true)
