# Multi-GPU. ddp_spawn, not ddp: Lightning's DDP subprocess launcher re-runs the
# Hydra script and breaks multirun (DESIGN.md); rollouts run on rank zero only.
defaults:
  - cpu
accelerator: gpu
devices: auto
strategy: ddp_spawn
