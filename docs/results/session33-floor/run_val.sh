#!/usr/bin/env bash
# Each floor (none, 1 cm, 1.5 cm) on validation scenes that chose nothing (start_seed=1: the rollout checks ran
# start_seed=0), 10 per push command, both of session 32's baseline checkpoints (training seeds 0 and 1).
# (Session 33 ran none and 1 cm first, then 1.5 cm: the same command per arm.)
# Usage: bash docs/results/session33-floor/run_val.sh RUNS_DIR OUT_DIR
set -euo pipefail
runs=$1; out=$2
for seed in 0 1; do
  ck=$(ls "$runs"/push-tfa-cpu-seed$seed/checkpoints/best-*.ckpt)
  for arm in none 0.01 0.015; do
    python eval.py ckpt="$ck" ee_floor=$([ $arm = none ] && echo null || echo $arm) seed_range=val start_seed=1 \
      episodes=10 workers=1 n_videos=0 teacher=null out="$out/val-seed$seed-floor-$arm"
  done
done
