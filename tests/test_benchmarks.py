"""The benchmarks compare like with like: paired rounds alternate their order, and the
scripts' own equality checks (same weights, same end state) hold on a smoke run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

from _bench import paired_rounds, spread  # noqa: E402


def test_paired_rounds_alternate_which_side_runs_first():
    ran: list[str] = []
    sides = {name: (lambda name=name: ran.append(name) or len(ran)) for name in ("a", "b")}
    values, orders = paired_rounds(sides, 4, lambda r, name, v: name)
    assert orders == [["a", "b"], ["b", "a"], ["a", "b"], ["b", "a"]]
    assert ran == ["a", "b", "b", "a", "a", "b", "b", "a"]
    assert values == {"a": [1, 4, 5, 8], "b": [2, 3, 6, 7]}  # each side's values in round order


def test_spread_is_median_and_quartiles_over_rounds():
    s = spread([1.0, 4.0, 2.0, 3.0, 10.0])
    assert (s["median"], s["min"], s["max"], s["q1"], s["q3"]) == (3.0, 1.0, 10.0, 2.0, 4.0)
    assert s["per_round"] == [1.0, 4.0, 2.0, 3.0, 10.0]
    assert spread([1.5])["median"] == spread([1.5])["q3"] == 1.5


def _run(script: str, *args: str) -> dict:
    out = subprocess.run([sys.executable, str(BENCH / script), "--quick", "--rounds", "2", *args],
                         capture_output=True, text=True, timeout=600, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_train_step_sides_make_identical_updates():
    # the main job's method settings (L_where on shifted frames reads batch["mask"]) at the tiny sizes
    r = _run("bench_train_step.py", "--set", "experiment=cpu")
    assert r["overrides"] == ["experiment=cpu"]
    assert r["same_batches_seen"] and r["max_weight_diff"] == 0.0
    assert "rollout" in r["left_out"] and r["loggers"] and "ModelCheckpoint" in r["callbacks"]
    assert r["order"] == [["lightning", "plain"], ["plain", "lightning"]] and len(r["ratio"]["per_round"]) == 2


@pytest.mark.slow
def test_env_step_bare_side_ends_in_the_envs_state():
    r = _run("bench_env_step.py")
    assert r["same_end_state"] and r["steps"] == 20 and len(r["ratio"]["per_round"]) == 2


@pytest.mark.slow
def test_denormal_sides_alternate_and_report_a_ratio():
    r = _run("bench_denormal.py")
    assert r["order"] == [["kept", "flushed"], ["flushed", "kept"]] and len(r["ratio"]["per_round"]) == 2
    assert r["kept_s"]["median"] > 0 and r["flushed_s"]["median"] > 0


@pytest.mark.slow
def test_memory_format_sides_give_the_same_losses_and_a_ratio():
    r = _run("bench_memory_format.py")
    (d, g), (d_cl, g_cl) = r["losses"]["default"], r["losses"]["channels_last"]
    assert d == pytest.approx(d_cl, rel=1e-4) and g == pytest.approx(g_cl, rel=1e-4) and g > 0
    assert r["order"] == [["default", "channels_last"], ["channels_last", "default"]] and len(r["ratio"]["per_round"]) == 2


@pytest.mark.slow
def test_teacher_bench_times_a_variant_on_the_same_batches_and_refuses_unknown_keys():
    """bench_teacher.py --vs: a fifth side, the step of a teacher with other keys, and its ratio to the default's;
    --unshared: a sixth, the step attending every query of a frame, and the default's ratio to it; --profile: the
    share of convolutions in the default step's self CPU time."""
    r = _run("bench_teacher.py", "--vs", "region_context=4", "--unshared", "--profile", "2")
    assert r["profile_steps"] == 2 and 0 < r["conv_share_of_self_cpu"] < 1
    assert r["ratio_vs"]["what"] == "step with region_context=4 / default step"
    assert len(r["ratio_vs"]["per_round"]) == 2 and r["ratio_vs"]["median"] > 0
    assert all("step_vs" in order and "unshared" in order for order in r["order"])
    assert r["ratio_shared"]["what"] == "default step / step attending every query"
    assert len(r["ratio_shared"]["per_round"]) == 2 and r["ratio_shared"]["median"] > 0
    bad = subprocess.run([sys.executable, str(BENCH / "bench_teacher.py"), "--quick", "--vs", "region_contxt=4"],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "--vs region_contxt=4" in bad.stderr and "region_context" in bad.stderr


@pytest.mark.parametrize("work", ["teacher", "policy"])
def test_malloc_probe_runs_both_sides(push_dataset, work):
    """probe_malloc.py: the teacher's step on real frames (or a fresh policy's D and G step) under glibc's
    defaults and with freed blocks held; both report their seconds, faults and system time per step
    (the figures are the measurement's, not checked)."""
    for side in ("default", "held"):
        out = subprocess.run([sys.executable, str(BENCH / "probe_malloc.py"), "--work", work, "--data", str(push_dataset),
                              "--task", "push", "--scale", "tiny", "--malloc", side, "--steps", "2", "--warmup", "1",
                              "--threads", "1"], capture_output=True, text=True, timeout=600, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        assert r["work"] == work and r["malloc"] == side and r["steps"] == 2
        assert r["s_per_step"] > 0 and r["minor_faults_per_step"] >= 0
