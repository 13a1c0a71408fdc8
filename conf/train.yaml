# python train.py model=tfa task=push        (the main job: data -> teacher -> policy -> evaluation)
# python train.py -m model=vae,tfa           (a sweep; one Hydra job per model)
defaults:
  - scale: cpu
  - task: push
  - sim: default
  - data: default
  - model: tfa
  - trainer: cpu
  - logger: wandb_offline
  - callbacks: default
  - disturbance: none
  - hydra: default
  - _self_
  - optional debug: null

seed: 0
# Resume: a path, or "last" (the run folder's checkpoints/last.ckpt; give hydra.run.dir of the killed run)
ckpt_path: null
# Where generated episode folders live; one dataset per task and scale, shared by all runs.
data_root: ${oc.env:TFA_DATA_ROOT,${hydra:runtime.cwd}/data}
# Evaluate the final policy in closed loop after training (the same runner as eval.py).
final_eval: true
torch_threads: ${oc.env:TFA_TORCH_THREADS,2}
