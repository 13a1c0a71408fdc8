# The task-focused attention teacher (paper Sec. 3.1, supplementary table; REFERENCE.md).
# python train.py model=teacher task=push
# Built by train.py as hydra.utils.instantiate(_target_, model=<this config>, data_info=<the dataset's>).
_target_: tfa_lightning.lit.teacher.LitTeacher
name: teacher
backbone: regions        # regions: a small CNN on each of grid x grid regions, trained from scratch
                         # vgg19: the paper's VGG19 conv5_4 features (k = 14 x 14, d_phi = 512), frozen
grid: 32                 # regions backbone: k = grid x grid regions
d_phi: 128               # regions backbone feature size (the paper's VGG19: 512)
region_width: 32         # regions backbone conv width
region_context: ${task.teacher_region_context}  # regions backbone: pixels around a region its feature also sees
                         # (0: none); per task (conf/task: push and pick 2, all 4)
vgg19_weights: null      # backbone=vgg19: a local torchvision VGG19 state dict (.pth); nothing is downloaded
train_backbone: false    # backbone=vgg19: fine-tune the VGG19 features too
d_v: 200                 # word embedding size
query: ${task.teacher_query}  # sentence: the text LSTM reads the whole command (the paper); content: only its
                         # colour and object words, so pick / push the white plate ask one query (beyond the paper);
                         # per task (conf/task: push and pick sentence, all content)
d_h: 200                 # text LSTM cell size
d_psi: 200               # joint text-visual space
d_tau: 200               # hidden size of the word MLP tau
# Beyond the paper's loss (both use scene-level labels or none, never pixels):
absent_weight: 1.0       # also ask each frame for the dataset's objects NOT in its scene (episode meta): their
                         # words must stay silent. Breaks "attention as a code" (naming the words from the arm)
entropy_weight: 0.02     # penalty on the attention's entropy: a peaked map cannot spell words by mixing regions
present_weight: 1.0      # also ask each frame for the dataset's objects that ARE in its scene (episode meta):
                         # each must be named from its own region, so one spot cannot answer for two objects
agree_weight: 0.0        # queries naming the same object (pick / push the white plate) attend alike on a frame:
                         # KL to their mean map (task=all only). At 1 it failed: both plate queries settled on one
                         # wrong spot (docs/results/session19-teacher/); query=content fixed them
robot_in_labels: false   # true (sessions 3-7): the white robot arm counts among every scene's objects, so "white" is
                         # never silenced and the detector learns that the gripper says it; false: only placed objects
queries_per_step: null   # absent/present queries asked per step, a random k of the dataset's commands (null: all)
warmup_epochs: 1         # epochs without the entropy penalty and the follow term: a diffuse map (and the
                         # detector) first, so that every region earns gradient before the map is sharpened
mil_weight: 1.0          # region word detector (tau on each region alone), multiple-instance learning from the
                         # scene's objects (episode meta): some region says each of their words, none the others
mil_sharpness: 5.0       # its smooth max over regions (logsumexp sharpness)
mil_background_weight: 0.0  # most regions say no colour or object word (mean BCE toward 0 over regions): a word
                         # spread over the table pays per region (task=all seed 0: "box" on the background); at 0.1
                         # no gain over three seeds, 1.0 collapses (docs/results/session23-teacher/)
mil_background_start: 0  # the epochs the background term is on, [start, stop) (0, null: all): task=all's blue box
mil_background_stop: null  # is won or lost in epoch 0, the white objects, which the term slows, found in epoch 1
mil_balance: ${task.teacher_mil_balance}  # true: per word, the batch's scenes that say it and those that do not
                         # weigh half each in the MIL term ("white" is said by 86% of task=all's scenes, and the white
                         # gripper answered it); per task (conf/task: push and pick false, all true)
mil_head: own            # own: a detector head of its own; shared: tau itself says each region's words
follow_weight: ${task.teacher_follow_weight}  # the attention follows the detector: KL to the regions that say the
                         # query's colour and object words (gradient to every region: no lock-in on the first spot
                         # found); per task (conf/task: push and pick 0, all 1 with the gate)
follow_temperature: ${task.teacher_follow_temperature}
follow_gate: ${task.teacher_follow_gate}  # none: every query follows; unnamed: weighted by 1 - how surely the query names
                         # its least sure colour / object word, so only queries stuck on a spot that names nothing follow
follow_floor: 0.0        # gate unnamed: each query follows with at least this weight (a found peak on the rim is
                         # still pulled to the detector's whole blob); 0: the gate alone. At 0.1: min up, mean down
                         # at three seeds (docs/results/session23-teacher/)
lr: 1.0e-3
weight_decay: 0.0
scheduler: ${task.teacher_scheduler}  # none: a constant lr (sessions 1-18); cosine: decay to 0 over the epochs, so
                         # the last epoch settles (a constant lr's per-command figures jump between epochs); per task
batch_size: 16           # 32 until session 17: twice the steps for about the same epoch time (1.04x at 1 thread, about
                         # 1.1x at 2); the white plate, push's slow command, went 0.03 / 0.09 / 0.24 to 0.11 / 0.59 /
                         # 0.81 at epochs 1-3 (docs/results/session17-teacher/)
frame_subsample: ${task.teacher_frame_subsample}  # every Nth frame (conf/task): consecutive 10 Hz frames are near-duplicates
epochs: ${scale.teacher_epochs}
mask:
  variant: gaussian      # gaussian (the paper) or authors (28x28 map, 7x7 max-pool, threshold, resize)
  sigma: 0.5             # gaussian: smoothing std in grid cells
  authors_size: 28
  authors_pool: 7
  threshold: 0.95        # authors: values under threshold x max are zeroed
