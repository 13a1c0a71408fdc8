"""The teacher ablation table of docs/results/session5-teacher/ from the runs' metrics.csv files:
python docs/results/session5-teacher/ablation_table.py > docs/results/session5-teacher/ablation_epochs.md
(validation episodes of data/push_cpu, every third frame: p on each command's target, per epoch)."""
import csv
from pathlib import Path

HERE = Path(__file__).parent
OFF = "model.absent_weight=0 model.entropy_weight=0 model.present_weight=0 model.mil_weight=0 model.warmup_epochs=0"
RUNS = [
    ("teacher-paper-loss", "the paper's loss alone", f"{OFF} model.epochs=3"),
    ("teacher-session4", "+ absent queries + entropy (session 4's default)", "model.present_weight=0 model.mil_weight=0 model.warmup_epochs=0 model.epochs=3"),
    ("teacher-present", "+ present queries", "model.mil_weight=0 model.warmup_epochs=0"),
    ("teacher-present-grid16", "+ present, grid 16", "model.mil_weight=0 model.warmup_epochs=0 model.grid=16 model.epochs=3"),
    ("teacher-present-warmup", "+ present, entropy warm-up 1 epoch", "model.mil_weight=0 model.epochs=3"),
    ("teacher-mil", "+ present, MIL (detector = tau) + follow, no warm-up", "model.mil_head=shared model.follow_weight=1 model.warmup_epochs=0 model.epochs=3"),
    ("teacher-mil2", "+ present, MIL (own head), warm-up, + follow from epoch 1", "model.follow_weight=1 model.epochs=4"),
    ("teacher-mil-nofollow", "**+ present, MIL (own head), warm-up: the new default**", "model.epochs=3"),
    ("teacher-mil-shared", "+ present, MIL (detector = tau), warm-up", "model.mil_head=shared model.epochs=3"),
    ("teacher-mil-context4", "+ present, MIL (own head), warm-up, region_context 4", "model.region_context=4 model.epochs=2"),
]
COLS = ["black_and_white_qr_box", "blue_box", "red_bowl", "white_plate"]


def f(v):
    return f"{float(v):.3f}" if v else "-"


print("| run | variant | epoch | qr box | blue box | red bowl | white plate | **min** | mean | look-alike | word retrieval |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for name, label, _ in RUNS:
    for r in (r for r in csv.DictReader(open(HERE / f"{name}.csv")) if r.get("val/attention_on_target")):
        per = [r.get(f"val/attention_on_target/push_{c}") for c in COLS]
        print(f"| {name} | {label} | {r['epoch']} | " + " | ".join(f(v) for v in per)
              + f" | **{f(r.get('val/attention_on_target_min'))}** | {f(r['val/attention_on_target'])} "
              f"| {f(r.get('val/attention_on_lookalike'))} | {f(r['val/word_retrieval'])} |")
print("\nRuns stopped early show the epochs they reached. Each row is "
      "`python train.py model=teacher task=push OVERRIDES name=RUN` on this commit's defaults:\n")
for name, _, o in RUNS:
    print(f"- {name}: `{o}`")
