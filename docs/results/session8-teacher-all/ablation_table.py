"""The teacher's labels ablation (``model.robot_in_labels``) from the runs' metrics.csv files:
python docs/results/session8-teacher-all/ablation_table.py > docs/results/session8-teacher-all/ablation_table.md
(validation episodes, the task's frame subsample: p on each command's target, last epoch)."""
from pathlib import Path

from tfa_lightning.report.attention import epochs_markdown

HERE = Path(__file__).parent
TABLES = [  # (task, [(metrics.csv, variant, the command that made it)])
    ("all", [
        (HERE.parent / "session7-teacher-all" / "metrics_all_teacher.csv", "robot in the labels (sessions 3-7)",
         "session 7, commit 02a0ccf: python train.py model=teacher task=all (here: model.robot_in_labels=true)"),
        (HERE / "metrics_all_teacher_s8.csv", "**placed objects only (the new default)**",
         "python train.py model=teacher task=all"),
    ]),
    ("push", [
        (HERE / "metrics_push_teacher_robot.csv", "robot in the labels (sessions 3-7)",
         "python train.py model=teacher task=push model.robot_in_labels=true"),
        (HERE / "metrics_push_teacher.csv", "**placed objects only (the new default)**",
         "python train.py model=tfa task=push (the main job's teacher, data/push_cpu/teachers/)"),
        (HERE / "metrics_push_teacher_robot_seed1.csv", "robot in the labels, seed 1",
         "python train.py model=teacher task=push seed=1 model.robot_in_labels=true"),
        (HERE / "metrics_push_teacher_seed1.csv", "**placed objects only, seed 1**",
         "python train.py model=teacher task=push seed=1"),
    ]),
]


for task, runs in TABLES:
    print(f"task={task} (data/{task}_cpu), last epoch:\n")
    print(epochs_markdown({label: path for path, label, _ in runs}, last=True))
    print("Each row:\n")
    for path, _, command in runs:
        print(f"- {path.name}: `{command}`")
    print()
