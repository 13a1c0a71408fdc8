"""The MDN's most probable mean against a draw, on the same validation scenes.

    python docs/results/session29-sample/sample_vs_mode.py MODE_RESULTS SAMPLE_RESULTS [MODE SAMPLE ...]

MODE_RESULTS: a rollout check's results.json (train.py, ``rollouts/epoch_NNN/``) or an eval.py folder run
with ``sample=false``; SAMPLE_RESULTS: ``eval.py ckpt=... seed_range=val sample=true`` of the same
checkpoint. Episodes are paired by (command, scene seed) on the scenes both hold; one line per pair of
files, then the pairs pooled (McNemar exact, ``report.tables.mcnemar``) and each side's failure counts.
"""

from __future__ import annotations

import sys
from collections import Counter

from tfa_lightning.report.tables import FAILURE_PHASES, STALL_STEPS, load_results, mcnemar


def episodes(path: str) -> dict[tuple[str, int], dict]:
    records = load_results(path)["protocols"]["benign"]["episodes"]
    return {(r["command"], int(r["seed"])): r for r in records}


def main(paths: list[str]) -> None:
    if not paths or len(paths) % 2:
        sys.exit(__doc__)
    pooled: dict[str, list] = {"mode": [], "sample": []}
    print("| mode | sample | scenes | mode % | sample % | mode only | sample only | McNemar p |")
    print("|---|---|---|---|---|---|---|---|")
    for mode_path, sample_path in zip(paths[::2], paths[1::2]):
        mode, sample = episodes(mode_path), episodes(sample_path)
        keys = sorted(set(mode) & set(sample))
        if not keys:
            sys.exit(f"{mode_path} and {sample_path} share no scene: give the same checkpoint's validation runs")
        a, b = [mode[k] for k in keys], [sample[k] for k in keys]
        pooled["mode"] += a
        pooled["sample"] += b
        t = mcnemar([bool(r["success"]) for r in a], [bool(r["success"]) for r in b])
        print(f"| {mode_path} | {sample_path} | {t['pairs']} | {100 * t['a_rate']:.1f} | {100 * t['b_rate']:.1f} "
              f"| {t['a_only']} | {t['b_only']} | {t['p']:.2g} |")
    t = mcnemar([bool(r["success"]) for r in pooled["mode"]], [bool(r["success"]) for r in pooled["sample"]])
    print(f"| **pooled** | | {t['pairs']} | {100 * t['a_rate']:.1f} | {100 * t['b_rate']:.1f} | {t['a_only']} "
          f"| {t['b_only']} | {t['p']:.2g} |")
    print()
    print("| side | success | " + " | ".join(FAILURE_PHASES) + " | stalled |")
    print("|---" * (len(FAILURE_PHASES) + 3) + "|")
    for side, records in pooled.items():
        fail = Counter(r["failure"] for r in records if not r["success"])
        # stalled as report.tables counts it; records of before session 27 lack the field
        known = all("still_steps" in r for r in records)
        stalled = sum(1 for r in records if not r["success"] and r["failure"] == "not_done"
                      and r["still_steps"] >= STALL_STEPS) if known else "?"
        print(f"| {side} | {sum(bool(r['success']) for r in records)} | "
              + " | ".join(str(fail[p]) for p in FAILURE_PHASES) + f" | {stalled} |")

if __name__ == "__main__":
    main(sys.argv[1:])
