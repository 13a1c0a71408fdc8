#!/usr/bin/env bash
# Does a refactor change behaviour? The same tiny main job (collection, teacher, masks, 2 policy
# epochs, rollout check, final evaluation) at two commits, then a diff of every logged metric and
# of every final-evaluation episode. Bit-identical output = no behaviour change.
#   bash benchmarks/same_behaviour.sh REV_A REV_B        (about 3 min per commit on 2 cores)
# Only meaningful across commits that keep the scenes and seeds (a new scene generator changes all).
set -euo pipefail
a=${1:?usage: same_behaviour.sh REV_A REV_B}; b=${2:?usage: same_behaviour.sh REV_A REV_B}
repo=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
work=$(mktemp -d)
trap 'git -C "$repo" worktree remove --force "$work/a" 2>/dev/null; git -C "$repo" worktree remove --force "$work/b" 2>/dev/null; rm -rf "$work"' EXIT
for side in a b; do
  rev=${!side}
  git -C "$repo" worktree add -q --detach "$work/$side" "$rev"
  (cd "$work/$side" && PYTHONPATH="$work/$side/src" TFA_DATA_ROOT="$work/$side-data" TFA_TORCH_THREADS=1 \
    WANDB_MODE=offline python train.py model=tfa task=push scale=tiny scale.policy_epochs=2 \
    final_eval.episodes=2 final_eval.baseline_episodes=1 final_eval.workers=1 \
    callbacks.rollout.episodes_per_command=1 callbacks.rollout.workers=1 logger=csv \
    data.collect_workers=1 hydra.run.dir="$work/$side-run" > "$work/$side.log" 2>&1) \
    || { echo "train.py failed at $rev: see the log below"; tail -30 "$work/$side.log"; exit 1; }
done
episodes() { python -c "import json,sys; d=json.load(open(sys.argv[1])); [print(e['command'], e['seed'], e['success'], e.get('steps')) for e in d['protocols']['benign']['episodes']]" "$1"; }
status=0
diff "$work/a-run/csv/metrics.csv" "$work/b-run/csv/metrics.csv" > /dev/null && echo "metrics.csv: identical ($(wc -l < "$work/a-run/csv/metrics.csv") lines)" || { echo "metrics.csv: DIFFERENT"; status=1; }
diff <(episodes "$work"/a-run/eval/epoch_*/policy/results.json) <(episodes "$work"/b-run/eval/epoch_*/policy/results.json) > /dev/null \
  && echo "final evaluation episodes: identical" || { echo "final evaluation episodes: DIFFERENT"; status=1; }
exit $status
