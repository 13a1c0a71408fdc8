"""Two evaluations of the same checkpoints, paired scene by scene (McNemar exact), with failure counts.

    python docs/results/session30-peak/paired_rules.py A1 B1 [A2 B2 ...] [--exclude CHECK1 CHECK2 ...]

Ai, Bi: results.json files (or their folders) of one checkpoint under two settings (eval.py ``action=``),
paired by (command, scene seed) on the scenes both hold. ``--exclude``: one results file per pair (a rollout
check that chose the checkpoint) whose scenes are left out, so the pairing counts only scenes that chose
nothing. One line per pair, then the pairs pooled, then each side's failures (``report.tables``' phases,
not_done split into stalled and short as its failure table does).
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from tfa_lightning.report.tables import FAILURE_PHASES, _parts, load_results, mcnemar


def episodes(path: str) -> dict[tuple[str, int], dict]:
    path = Path(path) / "results.json" if Path(path).is_dir() else Path(path)
    return {(r["command"], int(r["seed"])): r for r in load_results(path)["protocols"]["benign"]["episodes"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", help="A1 B1 [A2 B2 ...]")
    ap.add_argument("--exclude", nargs="*", default=[], help="one results file per pair: its scenes are left out")
    args = ap.parse_args()
    if len(args.pairs) % 2 or (args.exclude and len(args.exclude) != len(args.pairs) // 2):
        ap.error("give A B per checkpoint, and with --exclude one file per pair")
    pooled: dict[str, list] = {"A": [], "B": []}
    print("| A | B | scenes | A % | B % | A only | B only | McNemar p |")
    print("|---|---|---|---|---|---|---|---|")
    for i, (pa, pb) in enumerate(zip(args.pairs[::2], args.pairs[1::2])):
        a, b = episodes(pa), episodes(pb)
        left_out = set(episodes(args.exclude[i])) if args.exclude else set()
        keys = sorted(set(a) & set(b) - left_out)
        if not keys:
            ap.error(f"{pa} and {pb} share no scene (outside --exclude): give the same checkpoint's runs")
        ra, rb = [a[k] for k in keys], [b[k] for k in keys]
        pooled["A"] += ra
        pooled["B"] += rb
        t = mcnemar([bool(r["success"]) for r in ra], [bool(r["success"]) for r in rb])
        print(f"| {pa} | {pb} | {t['pairs']} | {100 * t['a_rate']:.1f} | {100 * t['b_rate']:.1f} "
              f"| {t['a_only']} | {t['b_only']} | {t['p']:.2g} |")
    t = mcnemar([bool(r["success"]) for r in pooled["A"]], [bool(r["success"]) for r in pooled["B"]])
    print(f"| **pooled** | | {t['pairs']} | {100 * t['a_rate']:.1f} | {100 * t['b_rate']:.1f} | {t['a_only']} "
          f"| {t['b_only']} | {t['p']:.2g} |")
    print()
    print("| side | success | " + " | ".join(FAILURE_PHASES) + " | stalled | short |")
    print("|---" * (len(FAILURE_PHASES) + 4) + "|")
    for side, records in pooled.items():
        fail = Counter(r["failure"] for r in records if not r["success"])
        stalled, short = _parts({"records": records}, "not_done")  # the failure table's split of not_done
        print(f"| {side} | {sum(bool(r['success']) for r in records)} | "
              + " | ".join(str(fail[p]) for p in FAILURE_PHASES)
              + f" | {stalled} | {short} |")


if __name__ == "__main__":
    main()
