"""Session 17's teacher runs from their metrics.csv files (validation episodes; p on each command's target):
the push screen epoch by epoch (data/push_cpu, every 3rd frame), then task=all's last epoch beside session 8's
(data/all_cpu, every 5th frame).
python docs/results/session17-teacher/curves_table.py > docs/results/session17-teacher/curves_table.md"""
from pathlib import Path

from tfa_lightning.report.attention import epochs_markdown

HERE = Path(__file__).parent
RUNS = [  # (metrics.csv, variant, the command that made it; all at 1 torch thread, three side by side)
    ("metrics_push_base.csv", "batch 32, lr 1e-3 (the default until session 17)",
     "python train.py model=teacher task=push model.batch_size=32 name=tA-base"),
    ("metrics_push_lr3e-3.csv", "batch 32, lr 3e-3", "python train.py model=teacher task=push model.batch_size=32 "
     "model.lr=3e-3 name=tB-lr3e-3"),
    ("metrics_push_bs16.csv", "**batch 16, lr 1e-3 (the new default)**",
     "python train.py model=teacher task=push name=tC-bs16"),
]

print(epochs_markdown({label: HERE / name for name, label, _ in RUNS}), end="")
print("\nEach row:\n")
for name, _, command in RUNS:
    print(f"- {name}: `{command}`")

ALL_RUNS = [
    (HERE.parent / "session8-teacher-all" / "metrics_all_teacher_s8.csv", "batch 32 (session 8: its data and machine)",
     "session 8, commit 52240b3: python train.py model=teacher task=all"),
    (HERE / "metrics_all_bs16.csv", "**batch 16 (the new default)**",
     "python collect.py task=all && python train.py model=teacher task=all name=all-bs16"),
    (HERE / "metrics_all_bs8.csv", "batch 8 (1 thread, beside the test suite)",
     "python train.py model=teacher task=all model.batch_size=8 name=all-bs8"),
]
print("\ntask=all, last epoch:\n")
print(epochs_markdown({label: path for path, label, _ in ALL_RUNS}, last=True), end="")
print("\nEach row:\n")
for path, _, command in ALL_RUNS:
    print(f"- {path.name}: `{command}`")
