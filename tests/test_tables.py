"""Table 1 bookkeeping: Wilson intervals, the disturbance rule, the files and their merge."""

from __future__ import annotations

import csv
import json
import math

import pytest

from tfa_lightning.core.commands import commands_for_task
from tfa_lightning.report import tables


def _wilson_by_hand(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    # Wilson (1927): (p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)
    p = k / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)


@pytest.mark.parametrize("k,n", [(0, 10), (5, 10), (10, 10), (3, 20), (57, 100)])
def test_wilson_matches_the_formula(k, n):
    low, high = tables.wilson(k, n)
    exp_low, exp_high = _wilson_by_hand(k, n)
    assert low == pytest.approx(exp_low, abs=1e-9) and high == pytest.approx(exp_high, abs=1e-9)


def test_wilson_known_values_and_bad_input():
    assert tables.wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert tables.wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert tables.wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert tables.wilson(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes"):
        tables.wilson(11, 10)


def _rec(sentence, seed, success, failure=None, fired=False):
    return {
        "command": sentence,
        "seed": seed,
        "success": success,
        "steps": 10,
        "failure": None if success else (failure or "never_reached"),
        "disturbances": [{"kind": "hands", "step": 5}] if fired else [],
    }


def test_benign_aggregate_per_command_task_and_overall():
    pick, push = commands_for_task("pick")[0].sentence, commands_for_task("push")[0].sentence
    recs = [_rec(pick, 1, True), _rec(pick, 2, False, "not_home"), _rec(push, 3, True), _rec(push, 4, True)]
    recs += [_rec(push, 5, False, "wrong_object")]
    agg = tables.aggregate(recs)
    assert agg["commands"][pick]["k"] == 1 and agg["commands"][pick]["n"] == 2
    assert agg["tasks"]["push"]["rate"] == pytest.approx(2 / 3)
    assert agg["overall"]["k"] == 3 and agg["overall"]["n"] == 5
    assert agg["overall"]["low"] == pytest.approx(_wilson_by_hand(3, 5)[0])
    assert agg["failures"] == {"never_reached": 0, "not_done": 0, "not_home": 1, "wrong_object": 1}


def test_disturbed_counts_only_episodes_where_it_fired():
    push = commands_for_task("push")[1].sentence
    recs = [
        _rec(push, 1, True, fired=True),
        _rec(push, 2, False, "not_done", fired=True),
        _rec(push, 3, False, "never_reached"),  # failed before the disturbance could fire
        _rec(push, 4, True),  # succeeded before it fired
    ]
    agg = tables.aggregate(recs, disturbed=True)
    assert (agg["episodes"], agg["counted"]) == (4, 2)
    assert agg["overall"]["k"] == 1 and agg["overall"]["n"] == 2
    assert agg["failures"]["not_done"] == 1 and agg["failures"]["never_reached"] == 0
    assert agg["not_fired"]["episodes"] == 2 and agg["not_fired"]["overall"]["k"] == 1
    assert agg["not_fired"]["failures"]["never_reached"] == 1
    assert agg["disturbance_kinds"] == {"hands": 2}


def test_unknown_failure_phase_is_an_error():
    push = commands_for_task("push")[0].sentence
    with pytest.raises(ValueError, match="failure phases"):
        tables.aggregate([_rec(push, 1, False, "exploded")])


def test_files_refuse_overwrite_and_combine_two_runs(tmp_path, capsys):
    push = [c.sentence for c in commands_for_task("push")]
    a = tables.results_payload(
        {"benign": [_rec(s, i, i % 2 == 0) for i, s in enumerate(push * 2)],
         "visual": [_rec(push[0], 9, True, fired=True), _rec(push[0], 10, False)]},
        {"method": "tfa"},
    )
    b = tables.results_payload({"benign": [_rec(s, i, False) for i, s in enumerate(push)]}, {"method": "random"})
    tables.write_results(tmp_path / "a", a)
    tables.write_results(tmp_path / "sweep" / "1", b)
    with pytest.raises(FileExistsError, match="results already exist"):
        tables.write_results(tmp_path / "a", b)
    saved = json.loads((tmp_path / "a" / "results.json").read_text())
    assert len(saved["protocols"]["benign"]["episodes"]) == 8
    assert saved["protocols"]["visual"]["aggregate"]["counted"] == 1
    with open(tmp_path / "a" / "results.csv") as f:
        mean = [r for r in csv.DictReader(f) if r["condition"] == "benign" and r["column"] == "mean"]
    assert mean[0]["k"] == "4" and mean[0]["n"] == "8"

    rows = tables.combine([tmp_path / "a", tmp_path / "sweep"])
    assert [(r["method"], r["condition"]) for r in rows] == [("tfa", "benign"), ("random", "benign"), ("tfa", "visual")]
    tables.main([str(tmp_path)])
    out = capsys.readouterr().out
    random_row = next(line for line in out.splitlines() if line.startswith("| benign | random | 0.0"))
    assert random_row.endswith("| 0.0 [0, 49] n=4 | 0.0 [0, 49] n=4 |")  # push mean, mean
    assert out.count("\n| benign |") == 4  # two runs x (success table + failure table)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no results.json"):
        tables.combine([tmp_path / "empty"])
