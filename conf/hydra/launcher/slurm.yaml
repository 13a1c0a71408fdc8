# SLURM sweeps through Hydra's submitit launcher (pip install "tfa-lightning[slurm]"):
#   python train.py -m hydra/launcher=slurm trainer=gpu scale=paper model=just_encoder,vae,wo_tfa,tfa
defaults:
  - submitit_slurm
timeout_min: 720
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 48
partition: null
name: ${hydra.job.name}
