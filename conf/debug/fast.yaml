# @package _global_
# python train.py debug=fast : one batch through every step, no rollouts, tiny everything.
defaults:
  - override /scale: tiny
trainer:
  fast_dev_run: true
final_eval:
  enabled: false
