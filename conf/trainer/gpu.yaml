defaults:
  - cpu
accelerator: gpu
devices: 1
precision: 32-true
