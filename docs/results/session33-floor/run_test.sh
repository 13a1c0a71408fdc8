#!/usr/bin/env bash
# The floor chosen on validation (1 cm: run_val.sh, val_table.md) on the test scenes of the main
# job's final evaluation (start_seed=0, 20 per push command), both baseline checkpoints; their no-floor test
# results are the runs' own final evaluations (<run>/eval/epoch_020/policy).
# Usage: bash docs/results/session33-floor/run_test.sh RUNS_DIR OUT_DIR
set -euo pipefail
runs=$1; out=$2
for seed in 0 1; do
  ck=$(ls "$runs"/push-tfa-cpu-seed$seed/checkpoints/best-*.ckpt)
  python eval.py ckpt="$ck" ee_floor=0.01 episodes=20 workers=1 n_videos=0 teacher=null out="$out/test-seed$seed-floor-0.01"
done
