#!/usr/bin/env bash
# A second floor, 1.5 cm (the finger then stays about 0.6 cm up, near the expert's 0.8-1.1 cm while pushing),
# on the same validation scenes as run_val.sh. Usage: bash docs/results/session33-floor/run_val_015.sh RUNS_DIR OUT_DIR
set -euo pipefail
runs=$1; out=$2
for seed in 0 1; do
  ck=$(ls "$runs"/push-tfa-cpu-seed$seed/checkpoints/best-*.ckpt)
  python eval.py ckpt="$ck" ee_floor=0.015 seed_range=val start_seed=1 episodes=10 workers=1 n_videos=0 teacher=null \
    out="$out/val-seed$seed-floor-0.015"
done
