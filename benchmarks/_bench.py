"""What every benchmark here shares: paired rounds in alternating order, a ratio's median and
spread over those rounds, the machine's load, and the one JSON line each script ends with.

A comparison is "like with like" only if both sides do the same work; the load a shared
machine adds is handled by pairing: each round times both sides back to back (round r runs
them in one order, round r + 1 in the other), the ratio is taken per round, and the
benchmark reports the median of those ratios with their min, max and quartiles.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any


def machine() -> dict[str, Any]:
    """CPU count and the 1-minute load average (a load near the core count makes timings noisy)."""
    return {"cpus": os.cpu_count(), "load_avg": round(os.getloadavg()[0], 2)}


def spread(values: list[float]) -> dict[str, Any]:
    """Median, min, max and quartiles (``statistics.quantiles``, inclusive) of per-round values."""
    v = [float(x) for x in values]
    q1, _, q3 = statistics.quantiles(v, n=4, method="inclusive") if len(v) > 1 else (v[0], v[0], v[0])
    r = lambda x: round(x, 4)  # noqa: E731
    return {"median": r(statistics.median(v)), "min": r(min(v)), "max": r(max(v)), "q1": r(q1), "q3": r(q3),
            "per_round": [r(x) for x in v]}


def paired_rounds(sides: dict[str, Callable[[], Any]], rounds: int, show: Callable[[int, str, Any], str]
                  ) -> tuple[dict[str, list[Any]], list[list[str]]]:
    """Run every side once per round, the order reversed every other round.

    ``sides`` maps a name to a callable returning that run's measurement; ``show(round, name,
    value)`` formats the line printed after each run. Returns the measurements per side (in
    round order) and the order each round ran in.
    """
    if rounds < 1:
        raise SystemExit(f"--rounds {rounds}: use 1 or more (>= 3 for a spread worth reading)")
    names = list(sides)
    values: dict[str, list[Any]] = {n: [] for n in names}
    orders = []
    for r in range(rounds):
        order = names if r % 2 == 0 else names[::-1]
        orders.append(list(order))
        for name in order:
            values[name].append(sides[name]())
            print(f"round {r + 1}/{rounds} {show(r, name, values[name][-1])}", flush=True)
    return values, orders


def ratio_line(what: str, stats: dict[str, Any], target: str | None = None) -> str:
    """One human-readable line: ``what`` median [min, max], IQR, over N rounds."""
    line = (f"{what}: median {stats['median']:.3f} over {len(stats['per_round'])} rounds "
            f"(min {stats['min']:.3f}, max {stats['max']:.3f}; IQR {stats['q1']:.3f}-{stats['q3']:.3f})")
    return line + (f"; target {target}" if target else "")


def busy_warning(before: dict[str, Any]) -> str | None:
    """A warning when the load average at the start (before this benchmark loaded the cores itself)
    says other processes were using them."""
    load = before["load_avg"]
    if before["cpus"] and load > 0.5 * before["cpus"]:
        return (f"WARNING: load average {load:.1f} on {before['cpus']} cores when the benchmark started: other "
                "processes (or a run that just ended: it is a 1-minute average) shared the machine; "
                "rerun on a quiet one for figures to quote")
    return None


def finish(result: dict[str, Any], before: dict[str, Any], started: float, timed: bool = True) -> None:
    """Print the busy-machine warning (timed benchmarks) and the final JSON line: ``result`` plus the
    command, the machine (load before and after) and the benchmark's wall time."""
    warning = busy_warning(before) if timed else None
    if warning:
        print(warning)
    result = {**result, "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
              "machine": {**before, "load_avg_end": round(os.getloadavg()[0], 2)},
              "wall_s": round(time.perf_counter() - started, 1), "busy": warning is not None}
    print(json.dumps(result))
