# Shared settings of the four policies (Table 1); each of tfa/vae/wo_tfa/just_encoder pulls this in
# and flips the switches. Built by train.py as hydra.utils.instantiate(_target_, model=<this config>,
# data_info=<the dataset's>). Sizes come from conf/scale, the experiment's method settings from
# conf/experiment (the keys marked "experiment"); everything else is stated here.
_target_: tfa_lightning.lit.policy.LitPolicy
name: ???
# Which parts of the one module are on (never copies of it):
use_generator: true         # G(z) -> x' (, m'); off = Just Encoder (E + motor)
use_discriminator: true     # D and the adversarial terms (L_real, L_fake, L_noise, L_GD, L_fea)
use_masks: true             # the masked branch: m' from G, D's masked head, m in L_rec (train.py trains or
                            # reuses the teacher and caches its masks for it)
use_prior: true             # L_prior and a sampled z; off: z = mu
use_state: false            # feed the normalised joint state to the motor net (the paper's policy does not)
# Command-blind (issue 9's learned floor): the command input I_c of E and G is replaced by a constant,
# the empty bag of words, in training and at run time, so the actions are a function of the frames
# alone. The training targets stay the command's (the expert's joint targets, D's object/colour
# classes, and with use_masks the teacher's masks m, which it made from the command): targets are
# never seen at run time. A blind policy's name must end in _blind (model=tfa_blind, wo_tfa_blind), so
# tables never mix it with the policy that reads the command.
blind: false
# experiment, beyond the paper: the command also scales and shifts E's channels after every stage (FiLM),
# besides the paper's concatenation midway (models/encoder.py). Alone it did not help at one seed
# (docs/results/session6-film/); with L_where on shifted frames it lets E find the named object
# (docs/results/session10-where/).
command_film: ${experiment.policy.command_film}
# experiment, beyond the paper: E's mu/logvar heads also read a spatial softmax (each channel's expected
# x, y) of the first map after the command joins (models/encoder.py SpatialSoftmax)
encoder_keypoints: ${experiment.policy.encoder_keypoints}
# experiment: how ||m' - m||^2 weights its pixels: uniform (the paper) | target (the teacher's mask pixels
# weigh as much together as the rest of the frame: lit/policy.py masked_rec_loss)
masked_rec: ${experiment.policy.masked_rec}
# experiment, beyond the paper: m' is drawn from z with its gradient stopped (a second G pass), so L_rec's
# m term and D's masked head in L_GD train G alone: G learns to draw what z holds, E learns from L_motor,
# L_where, L_prior and the x' terms (lit/policy.py visual_forward). The paper: false (the masked branch trains E).
# Policies without the masked branch (wo_tfa, vae, just_encoder) have no m': for them it changes nothing.
masked_detach: ${experiment.policy.masked_detach}
# experiment, beyond the paper: what D's masked head in L_GD trains: both (E and G, the paper) | encoder (E
# alone, through a second pass of G with its weights held): G's m' then learns from L_rec's m term only, while
# the head still asks z for the named object (lit/policy.py visual_forward). Needs the masked branch and D.
masked_gd: ${experiment.policy.masked_gd}
# experiment, beyond the paper: shift each training window by up to this many pixels (0: off; models/augment.py)
augment_shift: ${experiment.policy.augment_shift}
# experiment, beyond the paper: L_where reads E on a copy of the visual frames shifted by up to this many
# pixels with their masks (0: on the frames as they are; lit/policy.py LitPolicy._where)
where_shift: ${experiment.policy.where_shift}
# Sizes (REFERENCE.md, scaled by the scale group)
image_size: ${scale.image_size}
width: ${scale.width}
z_dim: ${scale.z_dim}
lstm_hidden: ${scale.lstm_hidden}
mdn_components: ${scale.mdn_components}
norm: batch                 # batch (paper) | group (for tiny batches)
res_blocks: ${experiment.policy.res_blocks}        # experiment: residual blocks after each deep stage of E and D
# experiment: frames per window that G and D see (L_rec, L_D, L_GD, L_fea); E and the motor see all.
# null = all (the paper); a few cut G/D cost by T/visual_frames (an unbiased estimate of the same losses).
visual_frames: ${experiment.policy.visual_frames}
generator_command: ${experiment.policy.generator_command}  # experiment: I_c concatenated midway in G (the authors' code)
# experiment, beyond the paper: G starts from z tiled over an image/8 grid with coordinate channels (a spatial
# broadcast decoder) instead of a linear map to image/16 (models/generator.py)
generator_broadcast: ${experiment.policy.generator_broadcast}
z_dropout: 0.5
mdn_sigma_min: 1.0e-3       # floor on MDN sigma (normalised joint units)
# L_D = real*L_real + fake*L_fake + noise*L_noise (eqs. 7-9)
# L_G = gd*L_GD + fea*L_fea + prior*L_prior + rec*L_rec + motor*L_motor (eqs. 10-14)
loss_weights:
  real: 1.0
  fake: 1.0
  noise: 1.0
  gd: ${experiment.policy.gd_weight}   # experiment
  rec: ${experiment.policy.rec_weight}                # experiment: L_rec weight (paper: 1)
  rec_masked: ${experiment.policy.rec_masked}  # experiment: weight of the ||m' - m||^2 term inside L_rec (paper: 1)
  prior: 0.0167             # 1/60: with kl_per_pixel this is the authors' KL / (H*W*3*60)
  motor: 1.0
  fea: 0.0                  # feature matching on f_D: available, off as in the paper's L_G
  where: 0.0                # beyond the paper, with masks: a linear read-out of z -> the teacher's mask centroid
                            # (TFA's experiment weight: conf/model/tfa.yaml; the others have no masks)
kl_per_pixel: true          # KL divided by 3*H*W, the scale of the per-pixel L_rec (authors' code)
optim:
  lr: ${experiment.policy.lr}                 # experiment: Adam, for both optimisers (D; E, G and motor)
  weight_decay: 1.0e-5
  betas: [0.9, 0.999]       # final code; the baseline used beta1 = 0.5
  grad_clip: 5.0            # max grad norm of each part (D, E, G, motor) per step (LitPolicy clips itself)
  scheduler: ${experiment.policy.scheduler}   # experiment: none | cosine (per epoch, over `epochs`)
epochs: ${scale.policy_epochs}
# Run time: the motor net re-reads the last agent_context latents from a zero LSTM state each
# step, as in training windows (null: carry the LSTM state through the episode, as the paper).
agent_context: ${scale.window}
# run time, how the action is read from the MDN (models/mdn.py ACTIONS): mode (the most probable component's
# mean, the paper's) | peak (the component mean of highest mixture density) | sample (a draw)
action: ${experiment.policy.action}
