"""Table 1 from per-episode records: strict success rates with 95% Wilson intervals.

The paper reports 10 tries per cell (an interval of about +-30 points); here
every cell carries its episode count and a Wilson score interval, so two
methods are only called different when their intervals say so, or when a
paired test on the same scenes says so (:func:`mcnemar`).

A record is ``EpisodeResult.record()`` (command sentence, seed, success,
lenient_success, steps, failure phase, disturbances fired). ``success`` is
strict: the named object's task done, the arm home and no other object moved
more than ``WRONG_MOVE``; ``lenient_success`` lets other objects move (the
paper's rule); tables show strict success in every cell and the lenient mean
as a last column. Task and overall means are command-weighted (the mean of the
per-command rates). A disturbance protocol runs on the benign scenes and
counts every episode (the unconditional rate); its row ``<name>, going well``
is the paper's rate, over the episodes that were going well when the first
disturbance struck (:func:`aggregate`).

Every results file says which seed range its scenes came from (``seed_range``,
read from the seeds themselves: ``core.seeds``); a table is made of one range
only, the test range unless asked otherwise.

``python -m tfa_lightning.report.tables DIR...`` merges the test-range
``results.json`` files found under the given folders (e.g. the runs of
``train.py -m model=tfa,wo_tfa seed=0,1,2``) into one table: per method and
condition the mean over training seeds with their standard deviation, and
paired comparisons of methods on the same test scenes (McNemar's exact test).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections import Counter
from collections.abc import Iterable, Sequence
from itertools import combinations
from pathlib import Path
from typing import Any

from scipy.stats import binomtest, norm

from tfa_lightning.core.commands import COMMANDS, TASKS, parse_command
from tfa_lightning.core.files import atomic_path, write_json_atomic, write_text_atomic
from tfa_lightning.core.seeds import RANGES, check_range, range_of

FORMAT_VERSION = 2  # 2: strict success beside lenient_success, and the seed range (issue 9)
FAILURE_PHASES = ("never_reached", "not_done", "not_home", "wrong_object")
# A not_done failure "stalled" when its hand stood still (rollout.runner.STILL) this many steps in a row: the
# policy at a fixed point. One that did not stall but got its target at least SHORT of the way stopped short.
STALL_STEPS = 10
SHORT = 0.5
RESULT_FILES = ("results.json", "results.md", "results.csv")
# (sim.world.WRONG_MOVE is 5 cm: tests/test_tables.py checks; importing sim here would load PyBullet,
# which prints to stdout, into a command whose stdout is the table)
SUCCESS_NOTE = (
    "Success is strict: the named object's task done, the arm home and no other object moved more than 5 cm. "
    "Cells: strict success % [95% Wilson interval] n=episodes, or over several training seeds their mean ± "
    "standard deviation (n = the episodes of all seeds); means over commands are command-weighted; "
    "'lenient mean': the same, other objects allowed to move (the paper's rule)."
)


def wilson(k: float, n: float, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of ``k`` successes in ``n`` tries; (0, 1) when n = 0.

    ``k`` and ``n`` may be fractional (an effective sample, see :func:`mean_cell`).
    """
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= successes <= tries, got {k} of {n}")
    if n == 0:
        return 0.0, 1.0
    z = float(norm.ppf(0.5 + confidence / 2))
    p = k / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, (centre - half) / (1 + z * z / n)), min(1.0, (centre + half) / (1 + z * z / n))


def rate_cell(k: int, n: int) -> dict[str, Any]:
    low, high = wilson(k, n)
    return {"k": k, "n": n, "rate": k / n if n else None, "low": low, "high": high}


def mean_cell(cells: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The command-weighted mean of per-command cells: every command counts the same.

    ``k`` and ``n`` are the pooled counts; the interval is Wilson's for the effective sample
    n_eff = C^2 / sum(1 / n_c) of a mean of C rates (the pooled n when all n_c are equal, where
    the mean is the pooled rate and the interval the pooled one).
    """
    cells = [c for c in cells if c["n"]]
    if not cells:
        return {"k": 0, "n": 0, "rate": None, "low": 0.0, "high": 1.0}
    rate = sum(c["rate"] for c in cells) / len(cells)
    n_eff = len(cells) ** 2 / sum(1 / c["n"] for c in cells)
    low, high = wilson(rate * n_eff, n_eff)
    return {"k": sum(c["k"] for c in cells), "n": sum(c["n"] for c in cells), "rate": rate, "low": low, "high": high}


def disturbance_fired(record: dict[str, Any]) -> bool:
    return len(record.get("disturbances") or []) > 0


def lenient(record: dict[str, Any]) -> bool:
    return bool(record.get("lenient_success", record["success"]))


def _summary(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Success per command, per task and overall (command-weighted), strict and lenient, plus failure phases."""
    by_command: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by_command.setdefault(r["command"], []).append(r)
    commands = {}
    # Table 1's column order, whatever order the episodes came in.
    order = [c.sentence for c in COMMANDS if c.sentence in by_command]
    order += sorted(set(by_command) - set(order))
    for sentence in order:
        rs = by_command[sentence]
        cmd = parse_command(sentence)
        commands[sentence] = {"name": cmd.name, "task": cmd.task, **rate_cell(sum(bool(r["success"]) for r in rs), len(rs)),
                              "lenient": rate_cell(sum(map(lenient, rs)), len(rs))}

    def means(cells: list[dict[str, Any]]) -> dict[str, Any]:
        return {**mean_cell(cells), "lenient": mean_cell([c["lenient"] for c in cells])}

    tasks = {}
    for task in TASKS:
        cells = [c for c in commands.values() if c["task"] == task]
        if cells:
            tasks[task] = means(cells)
    failures = Counter(r["failure"] for r in records if not r["success"])
    unknown = set(failures) - set(FAILURE_PHASES)
    if unknown:
        raise ValueError(f"unknown failure phases {sorted(map(str, unknown))}; expected one of {FAILURE_PHASES}")
    return {
        "commands": commands,
        "tasks": tasks,
        "overall": means(list(commands.values())),
        "failures": {phase: failures.get(phase, 0) for phase in FAILURE_PHASES},
    }


def struck_going_well(record: dict[str, Any]) -> bool:
    """The first disturbance struck while the episode was going well (``going_well``: sim/disturbances.py)."""
    fired = record.get("disturbances") or []
    return bool(fired) and bool(fired[0].get("going_well"))


def aggregate(records: Sequence[dict[str, Any]], disturbed: bool = False) -> dict[str, Any]:
    """Table 1's numbers for one protocol.

    Every episode counts, disturbed or not: a disturbance protocol runs on the benign
    protocol's scenes, so its rate is the unconditional one and compares with the benign
    rate scene by scene. With ``disturbed`` also: ``going_well``, the paper's rate (only
    the episodes that were going well when the first disturbance struck), ``not_fired``
    (the episodes no disturbance struck: they ended first, or the state trigger never found
    them going well), ``not_going_well`` (struck while not going well, left out of the
    paper's rate) and the kinds that struck.
    """
    out = {"disturbed": disturbed, "episodes": len(records), "counted": len(records), **_summary(records)}
    if disturbed:
        well = [r for r in records if struck_going_well(r)]
        rest = [r for r in records if not disturbance_fired(r)]
        out["going_well"] = {"episodes": len(well), **_summary(well)}
        out["not_fired"] = {"episodes": len(rest), **_summary(rest)}
        out["not_going_well"] = len(records) - len(well) - len(rest)
        kinds = Counter(d["kind"] for r in records for d in r.get("disturbances") or [])
        out["disturbance_kinds"] = dict(sorted(kinds.items()))
    return out


def records_range(records: Iterable[dict[str, Any]], where: str = "these episodes") -> str | None:
    """The one seed range the records' scenes come from (None without records); mixed ranges are an error."""
    found = sorted({range_of(r["seed"]) for r in records}, key=RANGES.index)
    if len(found) > 1:
        raise ValueError(f"{where} mix scenes of the seed ranges {found}: a table holds one range only")
    return found[0] if found else None


# ---------------------------------------------------------------- table rows

def table_rows(results: dict[str, Any], source: str | None = None) -> list[dict[str, Any]]:
    """One row per protocol of a results.json payload: method, condition, its cells and its episodes."""
    meta = results.get("meta", {})
    rows = []
    for condition, block in results["protocols"].items():
        agg = block["aggregate"]
        cells = {c["name"]: c for c in agg["commands"].values()}
        cells.update({f"{task} mean": cell for task, cell in agg["tasks"].items()})
        cells["mean"] = agg["overall"]
        not_fired = agg["not_fired"]["episodes"] if agg["disturbed"] else 0
        rows.append({"method": meta.get("method", "?"), "condition": condition, "cells": cells,
                     "failures": agg["failures"], "not_fired": not_fired, "disturbed": agg["disturbed"],
                     "seed_range": results.get("seed_range"), "training_seed": meta.get("training_seed"),
                     "ckpt": meta.get("ckpt"), "records": block["episodes"], "source": source, "seeds": 1})
    return rows + going_well_rows(results, source)


def going_well_rows(results: dict[str, Any], source: str | None = None) -> list[dict[str, Any]]:
    """The paper's rate of each disturbed protocol as a row of its own, condition ``<name>, going well``:
    its episodes that were going well when the first disturbance struck."""
    protocols = {}
    for name, block in results["protocols"].items():
        if block["aggregate"]["disturbed"]:
            well = [r for r in block["episodes"] if struck_going_well(r)]
            protocols[f"{name}, going well"] = {"episodes": well, "aggregate": aggregate(well)}
    return table_rows(dict(results, protocols=protocols), source) if protocols else []


def _columns(rows: Iterable[dict[str, Any]]) -> list[str]:
    present = {name for row in rows for name in row["cells"]}
    order = [c.name for c in COMMANDS] + [f"{t} mean" for t in TASKS] + ["mean"]
    return [c for c in order if c in present]


def _fmt(cell: dict[str, Any] | None) -> str:
    if cell is None or not cell["n"]:
        return "-"
    if cell.get("seeds", 1) > 1:  # merged over training seeds: mean +- their standard deviation
        return f"{100 * cell['rate']:.1f} ± {100 * cell['sd']:.1f} ({cell['seeds']} seeds, n={cell['n']})"
    return f"{100 * cell['rate']:.1f} [{100 * cell['low']:.0f}, {100 * cell['high']:.0f}] n={cell['n']}"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Table 1 in Markdown: strict success per command and the means, the lenient mean, then failure phases."""
    cols = _columns(rows)
    lines = [
        SUCCESS_NOTE,
        "",
        "| condition | method | " + " | ".join(cols) + " | lenient mean |",
        "|---|---|" + "---|" * (len(cols) + 1),
    ]
    for row in rows:
        mean = row["cells"].get("mean")
        lines.append(
            f"| {row['condition']} | {row['method']} | "
            + " | ".join(_fmt(row["cells"].get(c)) for c in cols)
            + f" | {_fmt(mean['lenient'] if mean else None)} |"
        )
    # Failure phases of the counted episodes. Of the not_done ones, "stalled" and "short" (STALL_STEPS,
    # SHORT); of the wrong_object ones, "rival": those that moved an object the command could have named (the
    # command not followed, not a bystander knocked); "not fired": episodes of a disturbance protocol none
    # struck. "?": records from before the field.
    # On pick, "held" too: of the not_done ones, those that held the target at some step (a grasp that failed in
    # the lift: dropped or taken) against the rest, which never closed on it (the grasp phase).
    parts = _PARTS_PICK if any(_is_pick(r) for row in rows for r in _records(row)) else _PARTS
    heads = [h for p in FAILURE_PHASES for h in (p, *parts.get(p, ()))] + ["not fired"]
    lines += ["", "| condition | method | " + " | ".join(heads) + " |", "|---|---|" + "---|" * len(heads)]
    for row in rows:
        counts = [c for p in FAILURE_PHASES for c in (row["failures"][p], *(_parts(row, p, parts) if p in parts else ()))]
        lines.append(f"| {row['condition']} | {row['method']} | " + " | ".join(map(str, counts + [row["not_fired"]])) + " |")
    return "\n".join(lines) + "\n"


# The failure table's columns under a phase: the parts of its failures, from the records' fields.
_PARTS = {"not_done": ("stalled", "short"), "wrong_object": ("rival",)}
_PARTS_PICK = {"not_done": ("stalled", "short", "held"), "wrong_object": ("rival",)}


def _records(row: dict[str, Any]) -> list[dict[str, Any]]:
    """A row's episode records, over all its replicates (training seeds)."""
    return [r for rep in row.get("replicates") or [row] for r in rep.get("records") or []]


def _is_pick(record: dict[str, Any]) -> bool:
    return parse_command(record["command"]).task == "pick"


def _parts(row: dict[str, Any], phase: str, parts: dict[str, tuple[str, ...]] = _PARTS) -> tuple[int | str, ...]:
    """The counts of ``parts[phase]`` over a row's episodes (all replicates) that failed in ``phase``; "?"
    unless every record carries the fields they need (a count over records from before them would be short)."""
    held = "held" in parts[phase]
    need = ("rival_moved",) if phase == "wrong_object" else ("still_steps", "phases") if held else ("still_steps",)
    records = _records(row)
    if not records or not all(k in r for r in records for k in need):
        return ("?",) * len(parts[phase])
    failed = [r for r in records if not r["success"] and r["failure"] == phase]
    if phase == "wrong_object":
        return (sum(bool(r["rival_moved"]) for r in failed),)
    stalled = [r["still_steps"] >= STALL_STEPS for r in failed]
    counts = sum(stalled), sum(not st and r["progress"] >= SHORT for st, r in zip(stalled, failed))
    if held:  # the world's phase was "lift" (the target in the hand) at some step
        counts += (sum("lift" in r["phases"] for r in failed),)
    return counts


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Long format: one line per (method, condition, column, measure) with k, n, rate, the interval,
    and, merged over training seeds, their number and standard deviation."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "condition", "column", "measure", "k", "n", "rate", "low", "high", "seeds", "sd",
                    "seed_range"])
        for row in rows:
            for col in _columns([row]):
                for measure in ("strict", "lenient"):
                    c = row["cells"][col] if measure == "strict" else row["cells"][col].get("lenient")
                    if c is None:
                        continue
                    w.writerow([row["method"], row["condition"], col, measure, c["k"], c["n"], c["rate"], c["low"],
                                c["high"], c.get("seeds", 1), c.get("sd"), row.get("seed_range")])


# ---------------------------------------------------------------- files

def results_payload(protocols: dict[str, list[dict[str, Any]]], meta: dict[str, Any]) -> dict[str, Any]:
    """results.json content: the seed range, per protocol its episode records and their aggregate.

    The disturbed protocols are those ``meta["disturbances"]`` configures (a scene-factor protocol is
    not one); without that key, every protocol but ``benign``.
    """
    disturbed = set(meta["disturbances"]) if "disturbances" in meta else set(protocols) - {"benign"}
    return {
        "format_version": FORMAT_VERSION,
        "seed_range": records_range((r for records in protocols.values() for r in records), "the protocols' episodes"),
        "meta": meta,
        "protocols": {
            name: {"episodes": list(records), "aggregate": aggregate(records, disturbed=name in disturbed)}
            for name, records in protocols.items()
        },
    }


def check_free(out_dir: str | Path) -> None:
    """Raise when ``out_dir`` already holds results (call it before the work, not only after).

    results.json is written last (:func:`write_results`), so it alone says the results are whole;
    a results.md or .csv without it is what a killed write left, and is replaced.
    """
    existing = Path(out_dir) / RESULT_FILES[0]
    if existing.exists():
        raise FileExistsError(
            f"results already exist: {existing}; choose another output folder (out=...) or remove them first"
        )


def write_results(out_dir: str | Path, results: dict[str, Any], overwrite: bool = False) -> list[Path]:
    """Write results.json, results.md and results.csv into ``out_dir``; never overwrite silently."""
    out = Path(out_dir)
    paths = [out / name for name in RESULT_FILES]
    if not overwrite:
        check_free(out)
    rows = table_rows(results)
    write_text_atomic(paths[1], markdown(rows))
    with atomic_path(paths[2]) as tmp:
        write_csv(rows, tmp)
    write_json_atomic(paths[0], results)  # last: its presence means the three are whole
    return paths


def load_results(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"cannot read results file {path}: {e}") from e
    if not isinstance(data, dict) or "protocols" not in data:
        raise ValueError(f"{path} is not a results.json (no protocols)")
    if data.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path} is a results.json of format version {data.get('format_version')!r}, this code reads "
            f"{FORMAT_VERSION} (strict success and seed ranges): rerun the evaluation that made it"
        )
    return data


def trained(row: dict[str, Any]) -> bool:
    """Whether a table row is a trained policy's (it names a training seed or a checkpoint), not the
    expert's, the command-blind expert's or the random policy's."""
    return row["training_seed"] is not None or row["ckpt"] is not None


def combine(paths: Iterable[str | Path], seed_range: str = "test",
            labels: Sequence[tuple[str | Path, str]] = ()) -> list[dict[str, Any]]:
    """Table rows of several runs (results.json files or folders holding them, searched recursively).

    ``labels`` [(folder, name)]: the trained policies' rows from results under ``folder`` are called
    ``name`` (two variants of one model, e.g. with and without an option, as two methods; the expert,
    random and blind-expert rows beside them keep their names).

    Only results of ``seed_range`` are taken: a file named on purpose from another range is an
    error; one found in a folder (e.g. the rollout checks of a run, on validation seeds) is left
    out, and a warning on stderr says which.
    """
    check_range(seed_range, "--seeds")
    files: list[tuple[Path, bool]] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.rglob("results.json"))
            if not found:
                raise FileNotFoundError(f"no results.json under {p}")
            files += [(f, False) for f in found]
        elif p.is_file():
            files.append((p, True))
        else:
            raise FileNotFoundError(f"{p} does not exist")
    rows, left_out = [], []
    for f, named in files:
        payload = load_results(f)
        found = payload.get("seed_range")
        if found != seed_range:
            if named:
                raise ValueError(f"{f} holds {found}-range results and this is a {seed_range} table: leave it out "
                                 f"or ask for a {found} table (--seeds {found})")
            left_out.append(f"{f} ({found})")
            continue
        new = table_rows(payload, source=str(f))
        for folder, name in labels:
            if f.resolve().is_relative_to(Path(folder).resolve()):
                for r in new:
                    if trained(r):
                        r["method"] = name
        rows += new
    if left_out:
        print(f"WARNING: left out {len(left_out)} results.json of another seed range than {seed_range!r} "
              "(validation-range results chose checkpoints; they never go into a test table):\n  "
              + "\n  ".join(left_out), file=sys.stderr)
    if not rows:
        raise FileNotFoundError(f"no {seed_range}-range results.json in {', '.join(map(str, paths))}")
    # Like Table 1: the benign block first, then each disturbance condition.
    return sorted(rows, key=lambda r: (r["condition"] != "benign", r["condition"]))


# ---------------------------------------------------------------- several training seeds

def _key(record: dict[str, Any]) -> tuple[str, int]:
    return record["command"], int(record["seed"])


def _replicates(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One method's rows in one condition as independent replicates.

    A trained policy's row is one replicate per training seed (or checkpoint); two different
    results for the same one are an error. The expert and the random policies do not depend on
    a training seed: their rows pool into one, each scene once.
    """
    pooled = [r for r in rows if not trained(r)]
    out: dict[Any, dict[str, Any]] = {}
    for r in filter(trained, rows):
        ident = r["training_seed"] if r["training_seed"] is not None else r["ckpt"]
        if ident in out and out[ident]["records"] != r["records"]:
            raise ValueError(f"two {r['condition']} results of {r['method']} for training seed/checkpoint {ident}: "
                             f"{out[ident]['source']} and {r['source']}; pass only one of them")
        out.setdefault(ident, r)
    replicates = list(out.values())
    if pooled:
        episodes: dict[tuple[str, int], dict[str, Any]] = {}
        for r in pooled:
            for rec in r["records"]:
                old = episodes.setdefault(_key(rec), rec)
                if (old["success"], lenient(old)) != (rec["success"], lenient(rec)):
                    raise ValueError(f"{r['method']} has two outcomes on {rec['command']!r} seed {rec['seed']} "
                                     f"({r['source']} and another file): were they made with other settings?")
        first = pooled[0]
        records = list(episodes.values())
        payload = {"meta": {"method": first["method"]}, "seed_range": first["seed_range"],
                   "protocols": {first["condition"]: {"aggregate": aggregate(records, disturbed=first["disturbed"]),
                                                      "episodes": records}}}
        row = table_rows(payload, source=", ".join(str(r["source"]) for r in pooled))[0]  # [1]: its going-well row
        replicates.append(row)
    return replicates


def _spread(cells: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Mean of one cell over replicates, with the sample standard deviation across them."""
    cells = [c for c in cells if c and c["n"]]
    rates = [c["rate"] for c in cells]
    mean = sum(rates) / len(rates)
    sd = math.sqrt(sum((r - mean) ** 2 for r in rates) / (len(rates) - 1)) if len(rates) > 1 else 0.0
    return {"k": sum(c["k"] for c in cells), "n": sum(c["n"] for c in cells), "rate": mean, "sd": sd,
            "seeds": len(rates), "rates": rates, "low": min(rates), "high": max(rates)}


def merge_seeds(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (condition, method): each cell the mean over training seeds and its spread.

    A method with one replicate keeps its own cells (and Wilson intervals). The means over
    commands are taken per seed (command-weighted), then averaged over seeds.
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["condition"], r["method"]), []).append(r)
    merged = []
    for (condition, method), group in groups.items():
        reps = _replicates(group)
        if len(reps) == 1:
            merged.append(dict(reps[0], replicates=reps))
            continue
        cells = {}
        for col in _columns(reps):
            cell = _spread([r["cells"].get(col) for r in reps])
            if "lenient" in reps[0]["cells"].get(col, {}):
                cell["lenient"] = _spread([r["cells"][col]["lenient"] for r in reps if col in r["cells"]])
            cells[col] = cell
        failures = {p: sum(r["failures"][p] for r in reps) for p in FAILURE_PHASES}
        merged.append({"method": method, "condition": condition, "cells": cells, "failures": failures,
                       "not_fired": sum(r["not_fired"] for r in reps), "seed_range": reps[0]["seed_range"],
                       "seeds": len(reps), "replicates": reps, "disturbed": reps[0]["disturbed"]})
    return merged


# ---------------------------------------------------------------- paired comparison

def mcnemar(a: Sequence[bool], b: Sequence[bool]) -> dict[str, Any]:
    """McNemar's exact test on paired outcomes (the same scenes): two-sided binomial test of the
    discordant pairs. ``a_only``: pairs A won and B lost; ``b_only``: the reverse."""
    if len(a) != len(b):
        raise ValueError(f"paired outcomes need equal lengths, got {len(a)} and {len(b)}")
    a_only = sum(1 for x, y in zip(a, b) if x and not y)
    b_only = sum(1 for x, y in zip(a, b) if y and not x)
    p = binomtest(min(a_only, b_only), a_only + b_only, 0.5).pvalue if a_only + b_only else 1.0
    return {"pairs": len(a), "a_rate": sum(map(bool, a)) / len(a) if len(a) else None,
            "b_rate": sum(map(bool, b)) / len(b) if len(b) else None, "a_only": a_only, "b_only": b_only,
            "p": float(p)}


def paired(rows: Sequence[dict[str, Any]], a: str, b: str, condition: str, measure: str = "strict") -> dict | None:
    """Methods ``a`` and ``b`` on the same scenes of ``condition`` (rows from :func:`merge_seeds`).

    Replicates are matched by training seed (a pooled expert or random row matches every one);
    episodes by (command, scene seed). None when the two share no episode.
    """
    by = {r["method"]: r for r in rows if r["condition"] == condition}
    if a not in by or b not in by:
        return None
    outcome = (lambda rec: bool(rec["success"])) if measure == "strict" else lenient

    def reps(row):
        return {r["training_seed"] if r["training_seed"] is not None else r["ckpt"]: r for r in row["replicates"]}

    ra, rb = reps(by[a]), reps(by[b])
    if None in ra or None in rb:  # a pooled baseline pairs with every replicate of the other
        matches = [(x, y) for x in ra.values() for y in rb.values()]
    else:
        matches = [(ra[k], rb[k]) for k in ra if k in rb]
    xa, xb = [], []
    for x, y in matches:
        other = {_key(rec): rec for rec in y["records"]}
        for rec in x["records"]:
            if _key(rec) in other:
                xa.append(outcome(rec))
                xb.append(outcome(other[_key(rec)]))
    if not xa:
        return None
    return {"condition": condition, "a": a, "b": b, "measure": measure, **mcnemar(xa, xb)}


def comparisons(rows: Sequence[dict[str, Any]], pairs: Sequence[tuple[str, str]] | None = None) -> list[dict]:
    """Paired tests per condition: the given method pairs, or every pair of trained methods."""
    out = []
    for condition in dict.fromkeys(r["condition"] for r in rows):
        methods = [r["method"] for r in rows if r["condition"] == condition]
        learnt = [m for m in methods if any(trained(rep) for r in rows if r["method"] == m for rep in r["replicates"])]
        for a, b in pairs if pairs is not None else combinations(learnt, 2):
            result = paired(rows, a, b, condition)
            if result is not None:
                out.append(result)
    return out


def comparison_markdown(results: Sequence[dict[str, Any]], seed_range: str = "test") -> str:
    lines = [f"Paired comparisons on the same {seed_range} scenes (strict success; McNemar's exact test, two-sided; "
             "replicates matched by training seed):", "",
             "| condition | A | B | pairs | A % | B % | A only | B only | p |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['condition']} | {r['a']} | {r['b']} | {r['pairs']} | {100 * r['a_rate']:.1f} | "
                     f"{100 * r['b_rate']:.1f} | {r['a_only']} | {r['b_only']} | {r['p']:.3g} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Merge results.json files into one Table 1 (mean over training "
                                                 "seeds) with paired comparisons of methods.")
    parser.add_argument("paths", nargs="+", help="results.json files or folders (searched recursively)")
    parser.add_argument("--seeds", default="test", help=f"the seed range of the table: {', '.join(RANGES)} "
                                                        "(default test; val for tuning)")
    parser.add_argument("--compare", nargs=2, action="append", metavar=("A", "B"),
                        help="paired test of methods A and B (repeatable; default: every pair of trained methods)")
    parser.add_argument("--label", nargs=2, action="append", default=[], metavar=("FOLDER", "NAME"),
                        help="call the trained policy of the results under FOLDER NAME (repeatable): two variants "
                             "of one model as two methods")
    parser.add_argument("--csv", help="also write the merged table as CSV here")
    args = parser.parse_args(argv)
    for folder, _ in args.label:
        if not Path(folder).is_dir():
            raise FileNotFoundError(f"--label {folder}: no such folder (give one of the result folders passed)")
    rows = merge_seeds(combine(args.paths, seed_range=args.seeds, labels=args.label))
    print(markdown(rows), end="")
    tests = comparisons(rows, [tuple(p) for p in args.compare] if args.compare else None)
    if tests:
        print()
        print(comparison_markdown(tests, args.seeds), end="")
    if args.csv:
        write_csv(rows, Path(args.csv))


if __name__ == "__main__":
    main()
