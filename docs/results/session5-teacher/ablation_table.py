"""The teacher ablation table of docs/results/session5-teacher/ from the runs' metrics.csv files:
python docs/results/session5-teacher/ablation_table.py > docs/results/session5-teacher/ablation_epochs.md
(validation episodes of data/push_cpu, every third frame: p on each command's target, per epoch)."""
from pathlib import Path

from tfa_lightning.report.attention import epochs_markdown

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
print(epochs_markdown({f"{name}: {label}": HERE / f"{name}.csv" for name, label, _ in RUNS}), end="")
print("\nRuns stopped early show the epochs they reached. Each row is "
      "`python train.py model=teacher task=push OVERRIDES name=RUN` on this commit's defaults:\n")
for name, _, o in RUNS:
    print(f"- {name}: `{o}`")
