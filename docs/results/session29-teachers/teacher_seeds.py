"""The teacher's p on target per push command at its last epoch (validation frames), one row per run.

    python docs/results/session29-teachers/teacher_seeds.py LABEL=RUN/csv/metrics.csv ...

The columns are what LitTeacher logs at each epoch's end (``val/attention_on_target/<command>``); the
white plate's row also gets its value at every epoch, to show whether it had settled.
"""

from __future__ import annotations

import csv
import sys

COMMANDS = ("push_red_bowl", "push_white_plate", "push_blue_box", "push_black_and_white_qr_box")


def epochs(path: str) -> list[dict[str, str]]:
    rows = [r for r in csv.DictReader(open(path)) if r.get("val/attention_on_target")]
    if not rows:
        sys.exit(f"{path}: no val/attention_on_target rows (not a teacher run's metrics.csv?)")
    return rows


def main(args: list[str]) -> None:
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__)
    print("| teacher | " + " | ".join(c.removeprefix("push_") for c in COMMANDS) + " | min | mean | white plate by epoch |")
    print("|---" * (len(COMMANDS) + 4) + "|")
    for label, path in (a.split("=", 1) for a in args):
        rows = epochs(path)
        last = rows[-1]
        cells = [f"{float(last[f'val/attention_on_target/{c}']):.3f}" for c in COMMANDS]
        plate = ", ".join(f"{float(r['val/attention_on_target/push_white_plate']):.2f}" for r in rows)
        print(f"| {label} | " + " | ".join(cells) + f" | {float(last['val/attention_on_target_min']):.3f} "
              f"| {float(last['val/attention_on_target']):.3f} | {plate} |")


if __name__ == "__main__":
    main(sys.argv[1:])
