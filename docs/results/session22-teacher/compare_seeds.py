"""Two teacher settings over their training seeds, from the runs' logged last epochs: the min over commands and
the mean, per run; their averages and medians; runs with a lost command (under 0.05) or meeting the min bar
(0.6); and an exact Mann-Whitney U test per figure (the seeds are independent draws, not pairs: runs differing
only in float rounding part within an epoch, section 1 of this folder's README). ``--paired``: the i-th runs of
A and B are twins (same seed, and the same epoch 0, as when B's extra term starts after it): also the per-seed
differences B - A and an exact Wilcoxon signed-rank test.

    cd docs/results/session22-teacher && python compare_seeds.py \\
        --a ../session20-teacher/metrics_all_gate_s0.csv ../session20-teacher/metrics_all_gate_s1.csv \\
            ../session20-teacher/metrics_all_default20_s2.csv ../session21-teacher/metrics_all_default21_s3.csv \\
            ../session21-teacher/metrics_all_default21_s4.csv \\
        --b metrics_all_bal_s0.csv metrics_all_bal_s1.csv metrics_all_bal_s2.csv metrics_all_bal_s3.csv \\
            metrics_all_bal_s4.csv
"""

from __future__ import annotations

import argparse
import statistics

from scipy.stats import mannwhitneyu, wilcoxon

from tfa_lightning.report.attention import logged_epochs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", nargs="+", required=True, help="metrics.csv of setting A's runs (one per seed)")
    ap.add_argument("--b", nargs="+", required=True, help="metrics.csv of setting B's runs")
    ap.add_argument("--paired", action="store_true", help="A's and B's i-th runs share a seed: a paired test too")
    args = ap.parse_args()
    if args.paired and len(args.a) != len(args.b):
        ap.error(f"--paired needs as many --a runs as --b runs ({len(args.a)} vs {len(args.b)}), in seed order")
    last = {side: [logged_epochs(path)[-1] for path in paths] for side, paths in (("A", args.a), ("B", args.b))}
    for figure in ("min", "mean"):
        a, b = ([run[figure] for run in last[s]] for s in ("A", "B"))
        test = mannwhitneyu(b, a, method="exact")
        print(f"{figure:4s}  A {', '.join(f'{v:.3f}' for v in a)}  (average {statistics.mean(a):.3f}, median "
              f"{statistics.median(a):.3f})\n      B {', '.join(f'{v:.3f}' for v in b)}  (average {statistics.mean(b):.3f}"
              f", median {statistics.median(b):.3f});  Mann-Whitney U {test.statistic:.0f}, p = {test.pvalue:.3f}")
        if args.paired:
            pair = wilcoxon(b, a, method="exact")
            print(f"      B - A per seed {', '.join(f'{y - x:+.3f}' for x, y in zip(a, b))};  "
                  f"Wilcoxon signed-rank W {pair.statistic:.0f}, p = {pair.pvalue:.3f}")
    for side in ("A", "B"):
        mins = [run["min"] for run in last[side]]
        print(f"{side}: runs with a command under 0.05: {sum(m < 0.05 for m in mins)} of {len(mins)}; "
              f"with min >= 0.6: {sum(m >= 0.6 for m in mins)} of {len(mins)}")


if __name__ == "__main__":
    main()
