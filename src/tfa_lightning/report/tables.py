"""Table 1 from per-episode records: success rates with 95% Wilson intervals.

The paper reports 10 tries per cell (an interval of about +-30 points); here
every cell carries its episode count and a Wilson score interval, so two
methods are only called different when their intervals say so.

A record is ``EpisodeResult.record()`` (command sentence, seed, success, steps,
failure phase, disturbances fired). For a disturbance protocol only episodes
in which a disturbance fired count (the paper's rule: disturbances are applied
to tries that were going well); the others are reported separately.

``python -m tfa_lightning.report.tables DIR...`` merges the ``results.json``
files found under the given folders (e.g. a ``train.py -m`` sweep) into one table.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from scipy.stats import binomtest

from tfa_lightning.core.commands import COMMANDS, TASKS, parse_command

FORMAT_VERSION = 1
FAILURE_PHASES = ("never_reached", "not_done", "not_home", "wrong_object")
RESULT_FILES = ("results.json", "results.md", "results.csv")


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of ``k`` successes in ``n`` tries; (0, 1) when n = 0."""
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= successes <= tries, got {k} of {n}")
    if n == 0:
        return 0.0, 1.0
    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def rate_cell(k: int, n: int) -> dict[str, Any]:
    low, high = wilson(k, n)
    return {"k": k, "n": n, "rate": k / n if n else None, "low": low, "high": high}


def disturbance_fired(record: dict[str, Any]) -> bool:
    return len(record.get("disturbances") or []) > 0


def _summary(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Success per command, per task (pooled over its episodes) and overall, plus failure phases."""
    by_command: dict[str, list[bool]] = {}
    for r in records:
        by_command.setdefault(r["command"], []).append(bool(r["success"]))
    commands = {}
    # Table 1's column order, whatever order the episodes came in.
    order = [c.sentence for c in COMMANDS if c.sentence in by_command]
    order += sorted(set(by_command) - set(order))
    for sentence in order:
        outcomes = by_command[sentence]
        cmd = parse_command(sentence)
        commands[sentence] = {"name": cmd.name, "task": cmd.task, **rate_cell(sum(outcomes), len(outcomes))}
    tasks = {}
    for task in TASKS:
        outcomes = [bool(r["success"]) for r in records if parse_command(r["command"]).task == task]
        if outcomes:
            tasks[task] = rate_cell(sum(outcomes), len(outcomes))
    failures = Counter(r["failure"] for r in records if not r["success"])
    unknown = set(failures) - set(FAILURE_PHASES)
    if unknown:
        raise ValueError(f"unknown failure phases {sorted(map(str, unknown))}; expected one of {FAILURE_PHASES}")
    return {
        "commands": commands,
        "tasks": tasks,
        "overall": rate_cell(sum(bool(r["success"]) for r in records), len(records)),
        "failures": {phase: failures.get(phase, 0) for phase in FAILURE_PHASES},
    }


def aggregate(records: Sequence[dict[str, Any]], disturbed: bool = False) -> dict[str, Any]:
    """Table 1's numbers for one protocol.

    With ``disturbed``, only episodes in which a disturbance fired are counted;
    the rest are summarised under ``not_fired`` (they say how often the policy
    never got far enough for the disturbance to trigger).
    """
    counted = [r for r in records if disturbance_fired(r)] if disturbed else list(records)
    out = {"disturbed": disturbed, "episodes": len(records), "counted": len(counted), **_summary(counted)}
    if disturbed:
        rest = [r for r in records if not disturbance_fired(r)]
        out["not_fired"] = {"episodes": len(rest), **_summary(rest)}
        kinds = Counter(d["kind"] for r in counted for d in r["disturbances"])
        out["disturbance_kinds"] = dict(sorted(kinds.items()))
    return out


# ---------------------------------------------------------------- table rows

def table_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per protocol of a results.json payload: method, condition and its cells."""
    method = results.get("meta", {}).get("method", "?")
    rows = []
    for condition, block in results["protocols"].items():
        agg = block["aggregate"]
        cells = {c["name"]: c for c in agg["commands"].values()}
        cells.update({f"{task} mean": cell for task, cell in agg["tasks"].items()})
        cells["mean"] = agg["overall"]
        not_fired = agg["not_fired"]["episodes"] if agg["disturbed"] else 0
        rows.append({"method": method, "condition": condition, "cells": cells, "failures": agg["failures"],
                     "not_fired": not_fired})
    return rows


def _columns(rows: Iterable[dict[str, Any]]) -> list[str]:
    present = {name for row in rows for name in row["cells"]}
    order = [c.name for c in COMMANDS] + [f"{t} mean" for t in TASKS] + ["mean"]
    return [c for c in order if c in present]


def _fmt(cell: dict[str, Any] | None) -> str:
    if cell is None or not cell["n"]:
        return "-"
    return f"{100 * cell['rate']:.1f} [{100 * cell['low']:.0f}, {100 * cell['high']:.0f}] n={cell['n']}"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Table 1 in Markdown: success % with the 95% Wilson interval and n, then failure phases."""
    cols = _columns(rows)
    lines = [
        "| condition | method | " + " | ".join(cols) + " |",
        "|---|---|" + "---|" * len(cols),
    ]
    for row in rows:
        lines.append(
            f"| {row['condition']} | {row['method']} | "
            + " | ".join(_fmt(row["cells"].get(c)) for c in cols)
            + " |"
        )
    # Failure phases of the counted episodes; "not fired": disturbed episodes left out (the paper's rule).
    heads = [*FAILURE_PHASES, "not fired"]
    lines += ["", "| condition | method | " + " | ".join(heads) + " |", "|---|---|" + "---|" * len(heads)]
    for row in rows:
        counts = [row["failures"][p] for p in FAILURE_PHASES] + [row["not_fired"]]
        lines.append(f"| {row['condition']} | {row['method']} | " + " | ".join(map(str, counts)) + " |")
    return "\n".join(lines) + "\n"


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Long format: one line per (method, condition, column) with k, n, rate and the interval."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "condition", "column", "k", "n", "rate", "low", "high"])
        for row in rows:
            for col in _columns([row]):
                c = row["cells"][col]
                w.writerow([row["method"], row["condition"], col, c["k"], c["n"], c["rate"], c["low"], c["high"]])


# ---------------------------------------------------------------- files

def results_payload(protocols: dict[str, list[dict[str, Any]]], meta: dict[str, Any]) -> dict[str, Any]:
    """results.json content: per protocol its episode records and their aggregate."""
    return {
        "format_version": FORMAT_VERSION,
        "meta": meta,
        "protocols": {
            name: {"episodes": list(records), "aggregate": aggregate(records, disturbed=name != "benign")}
            for name, records in protocols.items()
        },
    }


def check_free(out_dir: str | Path) -> None:
    """Raise when ``out_dir`` already holds results (call it before the work, not only after)."""
    existing = [str(Path(out_dir) / n) for n in RESULT_FILES if (Path(out_dir) / n).exists()]
    if existing:
        raise FileExistsError(
            f"results already exist: {', '.join(existing)}; choose another output folder (out=...) "
            "or remove them first"
        )


def write_results(out_dir: str | Path, results: dict[str, Any], overwrite: bool = False) -> list[Path]:
    """Write results.json, results.md and results.csv into ``out_dir``; never overwrite silently."""
    out = Path(out_dir)
    paths = [out / name for name in RESULT_FILES]
    if not overwrite:
        check_free(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = table_rows(results)
    paths[0].write_text(json.dumps(results, indent=1))
    paths[1].write_text(markdown(rows))
    write_csv(rows, paths[2])
    return paths


def load_results(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"cannot read results file {path}: {e}") from e
    if not isinstance(data, dict) or data.get("format_version") != FORMAT_VERSION or "protocols" not in data:
        raise ValueError(f"{path} is not a results.json of format version {FORMAT_VERSION}")
    return data


def combine(paths: Iterable[str | Path]) -> list[dict[str, Any]]:
    """Table rows of several runs (results.json files or folders holding them, searched recursively)."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.rglob("results.json"))
            if not found:
                raise FileNotFoundError(f"no results.json under {p}")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise FileNotFoundError(f"{p} does not exist")
    rows = [row for f in files for row in table_rows(load_results(f))]
    # Like Table 1: the benign block first, then each disturbance condition.
    return sorted(rows, key=lambda r: (r["condition"] != "benign", r["condition"]))


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Merge results.json files into one Table 1.")
    parser.add_argument("paths", nargs="+", help="results.json files or folders (searched recursively)")
    parser.add_argument("--csv", help="also write the merged table as CSV here")
    args = parser.parse_args(argv)
    rows = combine(args.paths)
    print(markdown(rows), end="")
    if args.csv:
        write_csv(rows, Path(args.csv))


if __name__ == "__main__":
    main()
