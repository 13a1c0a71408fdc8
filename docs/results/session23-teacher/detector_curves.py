"""Per epoch, the logged val/detector_on_target of each command (where the follow term's target map lies).

    python detector_curves.py metrics_all_bg01_s3.csv ../session22-teacher/metrics_all_bal_s3.csv
"""
import csv
import sys

for f in sys.argv[1:]:
    rows = list(csv.DictReader(open(f)))
    keys = [k for k in rows[0] if k.startswith("val/detector_on_target/")]
    for r in rows:
        if r.get(keys[0]):
            print(f.split("/")[-3] if f.endswith("metrics.csv") else f.split("/")[-1], r["epoch"],
                  " ".join("%s=%.2f" % (k.split("/")[-1][5:15], float(r[k])) for k in keys))
