# SLURM sweeps: pip install "tfa-lightning[slurm]"; python train.py -m hydra/launcher=submitit_slurm ...
# This file only keeps the run/sweep folder layout; pick the launcher on the command line.
defaults:
  - default
