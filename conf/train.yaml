# python train.py model=tfa task=push        (the main job: data -> teacher -> policy -> evaluation)
# python train.py -m model=vae,tfa           (a sweep; one Hydra job per model)
# python train.py scale=paper                (the authors' sizes and, with them, experiment=paper)
defaults:
  - scale: cpu          # sizes (conf/scale)
  # The method's settings (conf/experiment): by default the experiment named like the scale;
  # any pair composes (scale=cpu experiment=paper: the paper's settings at cpu sizes; give it
  # its own name=..., the run folder is named after the scale, and its own data_root=...: its
  # demonstrations are clean, the cpu experiment's DART).
  - experiment: ${scale}
  - task: push
  - sim: default
  - data: default
  - model: tfa
  - model@teacher: teacher   # the teacher a policy with masks uses when model.teacher.ckpt is null
  - trainer: cpu
  - logger: wandb_offline
  - callbacks: default
  - disturbance: none
  - hydra: default
  - _self_
  - debug: null

seed: 0
# The run folder (outputs/${name}) and wandb run name.
name: ${task.name}-${model.name}-${scale.name}-seed${seed}
# Resume: a checkpoint path, or "last": the run folder's checkpoints/last.ckpt (the same
# command finds the same folder, outputs/${name}).
ckpt_path: null
# Where generated episode folders live; one dataset per task and scale, shared by all runs.
data_root: ${oc.env:TFA_DATA_ROOT,${hydra:runtime.cwd}/data}
# true: replace the dataset at data.root when it was collected with other settings (collect.py's overwrite=true)
data_overwrite: false
# Closed-loop evaluation of the best checkpoint after training (the same runner as eval.py),
# with the scripted expert (ceiling) and a random policy (floor) in the same table.
final_eval:
  enabled: true
  episodes: ${scale.eval_episodes}     # per command
  baseline_episodes: 5                 # per command, for the expert and random rows
  start_seed: 0
  workers: 2
# Teachers are trained once per dataset and teacher config and shared by every run on it.
teacher_root: ${data.root}/teachers
torch_threads: ${oc.env:TFA_TORCH_THREADS,2}
# true: the policy's conv nets train in channels-last memory (NHWC), the same losses to float rounding; checkpoints
# load into either format. Measured (benchmarks/bench_memory_format.py, session 12): D+G step 0.89x the time at
# 1 torch thread (two runs side by side, TFA_TORCH_THREADS=1), 0.99x at 2 threads (the main job): off by default.
channels_last: false
