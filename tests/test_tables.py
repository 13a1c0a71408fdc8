"""Table 1 bookkeeping: Wilson intervals, strict and lenient success, command-weighted means, the
disturbance rule, seed ranges, the files, the merge over training seeds and the paired test."""

from __future__ import annotations

import csv
import json
import math

import pytest

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.core.seeds import eval_seed, range_of
from tfa_lightning.report import tables
from tfa_lightning.sim.world import WRONG_MOVE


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


def _rec(sentence, episode, success, failure=None, fired=False, lenient=None, seed_range="test", going_well=True):
    """A record on the scene of ``episode`` of ``sentence`` in ``seed_range`` (as evaluate makes them)."""
    index = next(i for i, c in enumerate(COMMANDS) if c.sentence == sentence)
    return {
        "command": sentence,
        "seed": eval_seed(0, index, episode, seed_range),
        "success": success,
        "lenient_success": success if lenient is None else lenient,
        "steps": 10,
        "failure": None if success else (failure or "never_reached"),
        "disturbances": [{"kind": "hands", "step": 5, "going_well": going_well}] if fired else [],
    }


def test_benign_aggregate_per_command_task_and_overall():
    pick, push = commands_for_task("pick")[0].sentence, commands_for_task("push")[0].sentence
    recs = [_rec(pick, 1, True), _rec(pick, 2, False, "not_home"), _rec(push, 3, True), _rec(push, 4, True)]
    recs += [_rec(push, 5, False, "wrong_object", lenient=True)]
    agg = tables.aggregate(recs)
    assert agg["commands"][pick]["k"] == 1 and agg["commands"][pick]["n"] == 2
    assert agg["commands"][push]["rate"] == pytest.approx(2 / 3)
    assert agg["commands"][push]["lenient"]["rate"] == 1.0  # the knocked distractor counts only strictly
    # Means over commands weigh every command alike: (1/2 + 2/3) / 2, not the pooled 3/5.
    assert agg["overall"]["rate"] == pytest.approx((1 / 2 + 2 / 3) / 2)
    assert agg["overall"]["k"] == 3 and agg["overall"]["n"] == 5
    assert agg["overall"]["lenient"]["rate"] == pytest.approx((1 / 2 + 1) / 2)
    assert agg["tasks"]["push"]["rate"] == pytest.approx(2 / 3)
    assert agg["failures"] == {"never_reached": 0, "not_done": 0, "not_home": 1, "wrong_object": 1}
    # With equal counts per command the weighted mean is the pooled rate, with the pooled interval.
    even = tables.aggregate(recs[:4] + [_rec(pick, 6, True)] + [_rec(push, 7, False)])
    assert even["overall"]["rate"] == pytest.approx(4 / 6)
    assert (even["overall"]["low"], even["overall"]["high"]) == pytest.approx(_wilson_by_hand(4, 6))


def test_disturbed_counts_every_episode_and_the_paper_rate_those_going_well():
    push = commands_for_task("push")[1].sentence
    recs = [
        _rec(push, 1, True, fired=True),
        _rec(push, 2, False, "not_done", fired=True),
        _rec(push, 3, False, "never_reached", fired=True, going_well=False),  # struck an episode already failing
        _rec(push, 4, False, "never_reached"),  # failed before the disturbance could strike
        _rec(push, 5, True),  # succeeded before it struck
    ]
    agg = tables.aggregate(recs, disturbed=True)
    assert (agg["episodes"], agg["counted"]) == (5, 5)  # unconditional: comparable with the benign rate
    assert agg["overall"]["k"] == 2 and agg["overall"]["n"] == 5
    assert agg["failures"]["not_done"] == 1 and agg["failures"]["never_reached"] == 2
    assert agg["going_well"]["episodes"] == 2 and agg["going_well"]["overall"]["k"] == 1  # the paper's rate
    assert agg["not_fired"]["episodes"] == 2 and agg["not_fired"]["overall"]["k"] == 1
    assert agg["not_fired"]["failures"]["never_reached"] == 1 and agg["not_going_well"] == 1
    assert agg["disturbance_kinds"] == {"hands": 3}
    payload = tables.results_payload({"benign": recs, "visual": recs, "light": recs},
                                     {"method": "tfa", "disturbances": {"visual": {"kinds": ["hands"]}}})
    rows = {r["condition"]: r for r in tables.table_rows(payload)}
    assert list(rows) == ["benign", "visual", "light", "visual, going well"]  # light: a scene factor, not disturbed
    assert rows["visual"]["not_fired"] == 2 and rows["light"]["not_fired"] == 0
    assert (rows["visual, going well"]["cells"]["mean"]["k"], rows["visual, going well"]["cells"]["mean"]["n"]) == (1, 2)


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
    assert len(saved["protocols"]["benign"]["episodes"]) == 8 and saved["seed_range"] == "test"
    assert saved["protocols"]["visual"]["aggregate"]["counted"] == 2
    with open(tmp_path / "a" / "results.csv") as f:
        mean = [r for r in csv.DictReader(f) if r["condition"] == "benign" and r["column"] == "mean"]
    assert [(r["measure"], r["k"], r["n"]) for r in mean] == [("strict", "4", "8"), ("lenient", "4", "8")]
    assert "Success is strict" in (tmp_path / "a" / "results.md").read_text()

    rows = tables.combine([tmp_path / "a", tmp_path / "sweep"])
    assert [(r["method"], r["condition"]) for r in rows] == [("tfa", "benign"), ("random", "benign"), ("tfa", "visual"),
                                                            ("tfa", "visual, going well")]
    tables.main([str(tmp_path)])
    out = capsys.readouterr().out
    random_row = next(line for line in out.splitlines() if line.startswith("| benign | random | 0.0"))
    assert random_row.endswith("| 0.0 [0, 49] n=4 | 0.0 [0, 49] n=4 | 0.0 [0, 49] n=4 |")  # push mean, mean, lenient
    assert out.count("\n| benign |") == 4  # two runs x (success table + failure table)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no results.json"):
        tables.combine([tmp_path / "empty"])


def test_seed_ranges_are_recorded_and_never_mixed_into_a_test_table(tmp_path, capsys):
    push = commands_for_task("push")[0].sentence
    test = tables.results_payload({"benign": [_rec(push, 0, True)]}, {"method": "tfa"})
    val = tables.results_payload({"benign": [_rec(push, 0, False, seed_range="val")]}, {"method": "tfa"})
    assert (test["seed_range"], val["seed_range"]) == ("test", "val")
    with pytest.raises(ValueError, match=r"mix scenes of the seed ranges \['val', 'test'\]"):
        tables.results_payload({"benign": [_rec(push, 0, True), _rec(push, 1, True, seed_range="val")]}, {})
    tables.write_results(tmp_path / "run" / "eval", test)
    tables.write_results(tmp_path / "run" / "rollouts" / "epoch_004", val)  # the callback's checks
    rows = tables.combine([tmp_path / "run"])  # the val result is left out, loudly
    assert len(rows) == 1 and rows[0]["seed_range"] == "test" and rows[0]["cells"]["mean"]["rate"] == 1.0
    assert "WARNING: left out 1 results.json" in capsys.readouterr().err
    with pytest.raises(ValueError, match="holds val-range results and this is a test table"):
        tables.combine([tmp_path / "run" / "rollouts" / "epoch_004" / "results.json"])
    assert tables.combine([tmp_path / "run"], seed_range="val")[0]["seed_range"] == "val"
    with pytest.raises(ValueError, match="--seeds='testing' is not a seed range"):
        tables.combine([tmp_path / "run"], seed_range="testing")
    old = dict(test, format_version=1)
    (tmp_path / "old.json").write_text(json.dumps(old))
    with pytest.raises(ValueError, match="format version 1.*rerun the evaluation"):
        tables.load_results(tmp_path / "old.json")


def _run(tmp_path, method, training_seed, outcomes, condition="benign"):
    """results.json of one training run: ``outcomes[c][e]`` = success of episode e of push command c."""
    push = [c.sentence for c in commands_for_task("push")]
    records = [_rec(push[c], e, ok) for c, row in enumerate(outcomes) for e, ok in enumerate(row)]
    payload = tables.results_payload({condition: records}, {"method": method, "training_seed": training_seed,
                                                            "ckpt": f"{method}-{training_seed}.ckpt"})
    tables.write_results(tmp_path / f"{method}-seed{training_seed}", payload)


def test_runs_merge_into_the_mean_over_training_seeds_and_a_paired_test(tmp_path, capsys):
    yes, no = [True] * 10, [False] * 10
    # tfa: seed 0 succeeds on commands 0-2 (75%), seed 1 on command 0-1 (50%); wo_tfa fails where tfa
    # fails and also on command 1 of seed 0.
    _run(tmp_path, "tfa", 0, [yes, yes, yes, no])
    _run(tmp_path, "tfa", 1, [yes, yes, no, no])
    _run(tmp_path, "wo_tfa", 0, [yes, no, yes, no])
    _run(tmp_path, "wo_tfa", 1, [yes, yes, no, no])
    push = [c.sentence for c in commands_for_task("push")]
    for copy in ("a", "b"):  # the expert's row of two runs: the same scenes, pooled once
        tables.write_results(tmp_path / f"expert-{copy}", tables.results_payload(
            {"benign": [_rec(s, e, True) for s in push for e in range(10)]}, {"method": "expert"}))
    rows = tables.merge_seeds(tables.combine([tmp_path]))
    by = {r["method"]: r for r in rows}
    tfa = by["tfa"]["cells"]
    assert tfa["mean"]["rate"] == pytest.approx(0.625) and tfa["mean"]["seeds"] == 2
    assert tfa["mean"]["sd"] == pytest.approx(math.sqrt(2 * 0.125**2))
    assert tfa["push_blue_box"]["rate"] == 0.5 and tfa["push_red_bowl"]["sd"] == 0.0
    assert by["expert"]["seeds"] == 1 and by["expert"]["cells"]["mean"]["n"] == 40  # not 80: deduplicated
    test = tables.paired(rows, "tfa", "wo_tfa", "benign")
    # Pairs matched by training seed and scene: tfa alone wins the 10 episodes of command 1, seed 0.
    assert (test["pairs"], test["a_only"], test["b_only"]) == (80, 10, 0)
    assert test["p"] == pytest.approx(2 * 0.5**10)
    tables.main([str(tmp_path), "--compare", "tfa", "wo_tfa"])
    out = capsys.readouterr().out
    assert "| benign | tfa | " in out and "62.5 ± 17.7 (2 seeds, n=80)" in out
    assert "| benign | tfa | wo_tfa | 80 | 62.5 | 50.0 | 10 | 0 | 0.00195 |" in out
    _run(tmp_path / "again", "tfa", 0, [no, no, no, no])  # another result for tfa seed 0
    with pytest.raises(ValueError, match="two benign results of tfa for training seed/checkpoint 0"):
        tables.merge_seeds(tables.combine([tmp_path]))


def test_label_makes_two_variants_of_one_model_two_methods_and_leaves_the_baselines_alone(tmp_path, capsys):
    """--label FOLDER NAME: runs of the same model (both "tfa") with and without an option compared as two
    methods on the same scenes; the expert row beside one of them keeps its name."""
    yes, no = [True] * 10, [False] * 10
    _run(tmp_path / "plain", "tfa", 0, [yes, no, no, no])
    _run(tmp_path / "shift", "tfa", 0, [yes, yes, yes, no])
    push = [c.sentence for c in commands_for_task("push")]
    tables.write_results(tmp_path / "shift" / "expert", tables.results_payload(
        {"benign": [_rec(s, e, True) for s in push for e in range(10)]}, {"method": "expert"}))
    with pytest.raises(ValueError, match="two benign results of tfa for training seed/checkpoint 0"):
        tables.merge_seeds(tables.combine([tmp_path]))  # unlabelled, they are one method twice
    tables.main([str(tmp_path), "--label", str(tmp_path / "shift"), "tfa_shift", "--compare", "tfa_shift", "tfa"])
    out = capsys.readouterr().out
    assert "| benign | tfa_shift | 100.0" in out and "| benign | tfa | 100.0" in out and "| benign | expert | " in out
    assert "| benign | tfa_shift | tfa | 40 | 75.0 | 25.0 | 20 | 0 |" in out
    with pytest.raises(FileNotFoundError, match="--label nowhere: no such folder"):
        tables.main([str(tmp_path), "--label", "nowhere", "x"])


def test_the_tables_note_states_the_worlds_wrong_move():
    assert f"no other object moved more than {100 * WRONG_MOVE:.0f} cm" in tables.SUCCESS_NOTE


def test_mcnemar_exact():
    assert tables.mcnemar([True] * 5, [True] * 5)["p"] == 1.0  # no discordant pair
    r = tables.mcnemar([True, True, True, False, False, True], [False, False, False, False, True, True])
    assert (r["a_only"], r["b_only"]) == (3, 1) and r["p"] == pytest.approx(0.625)  # 2 * P(X <= 1), X ~ B(4, 1/2)
    with pytest.raises(ValueError, match="equal lengths"):
        tables.mcnemar([True], [True, False])
    assert range_of(_rec(commands_for_task("pick")[0].sentence, 3, True)["seed"]) == "test"


def test_the_failure_table_counts_rivals_moved():
    """Of the wrong_object failures, those that moved an object the command could have named (the command
    not followed) are counted apart from bystanders knocked; records from before the field show "?"."""
    push = commands_for_task("push")[0].sentence
    recs = [_rec(push, 1, True), _rec(push, 2, False, "wrong_object"), _rec(push, 3, False, "wrong_object")]
    recs[1]["rival_moved"], recs[2]["rival_moved"], recs[0]["rival_moved"] = True, False, False
    payload = {"meta": {"method": "tfa"}, "protocols": {"benign": {"episodes": recs, "aggregate": tables.aggregate(recs)}}}
    table = tables.markdown(tables.table_rows(payload))
    assert "| never_reached | not_done | stalled | short | not_home | wrong_object | rival | not fired |" in table
    assert "| benign | tfa | 0 | 0 | ? | ? | 0 | 2 | 1 | 0 |" in table
    for r in recs:
        del r["rival_moved"]
    assert "| benign | tfa | 0 | 0 | ? | ? | 0 | 2 | ? | 0 |" in tables.markdown(tables.table_rows(payload))


def test_the_failure_table_splits_unfinished_tasks_into_stalled_and_short():
    """Of the not_done failures: stalled (the hand still STALL_STEPS steps in a row: a fixed point), else short
    (the target SHORT of the way or further); the rest missed it. Other failures are not counted in either."""
    push = commands_for_task("push")[0].sentence
    kinds = [  # (failure, still_steps, progress)
        ("not_done", tables.STALL_STEPS, 0.1), ("not_done", tables.STALL_STEPS - 1, tables.SHORT),
        ("not_done", 0, 0.9), ("not_done", 3, tables.SHORT - 0.01), ("never_reached", 50, 0.0),
    ]
    recs = []
    for i, (failure, still, progress) in enumerate(kinds):
        recs.append(_rec(push, i, False, failure) | {"still_steps": still, "progress": progress})
    recs.append(_rec(push, 9, True) | {"still_steps": 0, "progress": 1.8})
    payload = {"meta": {"method": "tfa"}, "protocols": {"benign": {"episodes": recs, "aggregate": tables.aggregate(recs)}}}
    assert "| benign | tfa | 1 | 4 | 1 | 2 | 0 | 0 | ? | 0 |" in tables.markdown(tables.table_rows(payload))
    del recs[-1]["still_steps"]  # one record from before the field: no count rather than a short one
    assert "| benign | tfa | 1 | 4 | ? | ? | 0 | 0 | ? | 0 |" in tables.markdown(tables.table_rows(payload))


def test_the_failure_table_tells_a_failed_grasp_from_a_failed_lift_on_pick():
    """On pick, of the not_done failures, "held" counts those whose hand held the target at some step (the world's
    phase "lift": the grasp closed on it, then the lift failed) apart from those that never closed on it; a
    push table has no such column, and records without the phases show "?"."""
    pick = commands_for_task("pick")[0].sentence
    phases = [["approach", "grasp"], ["approach", "grasp", "lift", "grasp"], ["approach", "grasp", "lift"]]
    recs = [_rec(pick, i, False, "not_done") | {"still_steps": 0, "progress": 0.2, "phases": ph}
            for i, ph in enumerate(phases)]
    recs.append(_rec(pick, 5, True) | {"still_steps": 0, "progress": 1.0, "phases": ["approach", "grasp", "lift",
                                                                                        "return", "done"]})
    payload = {"meta": {"method": "tfa"}, "protocols": {"benign": {"episodes": recs, "aggregate": tables.aggregate(recs)}}}
    table = tables.markdown(tables.table_rows(payload))
    assert "| never_reached | not_done | stalled | short | held | not_home | wrong_object | rival | not fired |" in table
    assert "| benign | tfa | 0 | 3 | 0 | 0 | 2 | 0 | 0 | ? | 0 |" in table
    del recs[0]["phases"]
    assert "| benign | tfa | 0 | 3 | ? | ? | ? | 0 | 0 | ? | 0 |" in tables.markdown(tables.table_rows(payload))
