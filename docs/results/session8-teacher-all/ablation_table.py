"""The teacher's labels ablation (``model.robot_in_labels``) from the runs' metrics.csv files:
python docs/results/session8-teacher-all/ablation_table.py > docs/results/session8-teacher-all/ablation_table.md
(validation episodes, the task's frame subsample: p on each command's target, last epoch)."""
import csv
from pathlib import Path

HERE = Path(__file__).parent
ALL = ["pick_black_dumbbell", "pick_blue_ring", "pick_red_bowl", "pick_red_bubbles", "pick_white_plate",
       "pick_white_towel", "push_black_and_white_qr_box", "push_blue_box", "push_red_bowl", "push_white_plate"]
PUSH = ALL[6:]
TABLES = [  # (task, its commands, [(metrics.csv, variant, the command that made it)])
    ("all", ALL, [
        (HERE.parent / "session7-teacher-all" / "metrics_all_teacher.csv", "robot in the labels (sessions 3-7)",
         "session 7, commit 02a0ccf: python train.py model=teacher task=all (here: model.robot_in_labels=true)"),
        (HERE / "metrics_all_teacher_s8.csv", "**placed objects only (the new default)**",
         "python train.py model=teacher task=all"),
    ]),
    ("push", PUSH, [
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


def f(v):
    return f"{float(v):.3f}" if v else "-"


for task, cols, runs in TABLES:
    print(f"task={task} (data/{task}_cpu):\n")
    print("| variant | epoch | " + " | ".join(c.replace("_", " ") for c in cols) + " | **min** | mean | look-alike |")
    print("|---|---|" + "---|" * (len(cols) + 3))
    for path, label, _ in runs:
        last = [r for r in csv.DictReader(open(path)) if r.get("val/attention_on_target")][-1]
        print(f"| {label} | {last['epoch']} | " + " | ".join(f(last.get(f"val/attention_on_target/{c}")) for c in cols)
              + f" | **{f(last['val/attention_on_target_min'])}** | {f(last['val/attention_on_target'])}"
              f" | {f(last['val/attention_on_lookalike'])} |")
    print("\nEach row:\n")
    for path, _, command in runs:
        print(f"- {path.name}: `{command}`")
    print()
