defaults:
  - wandb_offline
wandb:
  offline: false
