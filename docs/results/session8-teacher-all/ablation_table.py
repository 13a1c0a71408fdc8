"""The task=all teacher's labels ablation from the runs' metrics.csv files:
python docs/results/session8-teacher-all/ablation_table.py
(validation episodes of data/all_cpu, every fifth frame: p on each command's target, last epoch)."""
import csv
from pathlib import Path

HERE = Path(__file__).parent
RUNS = [  # (metrics.csv, variant, the command that made it)
    (HERE.parent / "session7-teacher-all" / "metrics_all_teacher.csv",
     "the robot counts among the scene's objects (sessions 3-7)",
     "python train.py model=teacher task=all  # commit 02a0ccf, where the robot was built in; here: model.robot_in_labels=true"),
    (HERE / "metrics_all_teacher_s8.csv", "**only placed objects (the new default)**",
     "python train.py model=teacher task=all"),
]
COLS = ["pick_black_dumbbell", "pick_blue_ring", "pick_red_bowl", "pick_red_bubbles", "pick_white_plate",
        "pick_white_towel", "push_black_and_white_qr_box", "push_blue_box", "push_red_bowl", "push_white_plate"]


def f(v):
    return f"{float(v):.3f}" if v else "-"


print("| variant | epoch | " + " | ".join(c.replace("_", " ") for c in COLS) + " | **min** | mean | look-alike |")
print("|---|---|" + "---|" * (len(COLS) + 3))
for path, label, _ in RUNS:
    last = [r for r in csv.DictReader(open(path)) if r.get("val/attention_on_target")][-1]
    print(f"| {label} | {last['epoch']} | " + " | ".join(f(last.get(f"val/attention_on_target/{c}")) for c in COLS)
          + f" | **{f(last['val/attention_on_target_min'])}** | {f(last['val/attention_on_target'])}"
          f" | {f(last['val/attention_on_lookalike'])} |")
print("\nEach row, on data/all_cpu (`python collect.py task=all`):\n")
for path, _, command in RUNS:
    print(f"- {path.name}: `{command}`")
