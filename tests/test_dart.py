"""DART demonstrations (sim/dart.py): the expert's hand pushed off its plan, its clean targets recorded."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tfa_lightning.core.commands import COMMANDS, commands_for_task
from tfa_lightning.core.seeds import train_seed
from tfa_lightning.data.datasets import collect_command
from tfa_lightning.data.episode import read_episode
from tfa_lightning.data.manifest import MANIFEST, read_manifest
from tfa_lightning.rollout.collect import collect_dataset
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.dart import check_expert_noise
from tfa_lightning.sim.expert import ScriptedExpert

NOISE = {"std": 0.02, "corr": 0.9}
HARD = {"std": 0.04, "corr": 0.9}  # the expert fails some scenes at this noise (session 26: 0.03 failed half)


def _gap(result) -> float:
    """How far the measured joints get from the recorded target a step before (rad, worst joint)."""
    return float(np.abs(result.states[1:, :7] - result.actions[:-1, :7]).max())


def test_noisy_expert_leaves_its_path_records_clean_targets_and_still_succeeds(env):
    """With noise the arm goes where no clean demonstration goes, the labels are the expert's own
    targets (the first one, before any offset, equals the clean expert's), a scene gives the same
    episode twice, and the expert still succeeds: each label steers back onto the plan."""
    gaps_clean, gaps_noisy, wins = [], [], 0
    for c in commands_for_task("push"):
        seed = train_seed(0, COMMANDS.index(c), 0)
        clean = run_episode(env, ScriptedExpert(env), c, seed, record=True)
        noisy = run_episode(env, ScriptedExpert(env, noise=NOISE), c, seed, record=True)
        assert clean.success, c.sentence
        np.testing.assert_allclose(noisy.actions[0], clean.actions[0], atol=1e-6)
        again = run_episode(env, ScriptedExpert(env, noise=NOISE), c, seed, record=True)
        np.testing.assert_array_equal(again.states, noisy.states)
        np.testing.assert_array_equal(again.actions, noisy.actions)
        gaps_clean.append(_gap(clean))
        gaps_noisy.append(_gap(noisy))
        wins += noisy.success
    # the clean expert's arm follows its targets within a few hundredths of a radian; the noisy one's
    # is pushed several times further off them (measured: median 0.024 against 0.144 rad)
    assert np.median(gaps_noisy) > 3 * np.median(gaps_clean), (gaps_clean, gaps_noisy)
    assert wins >= 3, f"the noisy expert succeeded in {wins} of 4 push scenes"


class _Executed:
    """The noisy expert, keeping per act the target it sent, its clean label and its plan segment."""

    def __init__(self, expert: ScriptedExpert) -> None:
        self.expert, self.rows = expert, []

    def reset(self, command) -> None:
        self.rows = []
        self.expert.reset(command)

    def act(self, frame):
        sent = self.expert.act(frame)
        self.rows.append((sent, self.expert.label, self.expert._seg))
        return sent


def test_on_pick_the_offset_fades_out_before_the_grasp_and_the_noisy_expert_still_picks(env):
    """Pick's plan: above the object, descend, touch, close, lift, home. DART moves the hand on the way
    to the object, fades out over the descent and is off from the touch to the lift, so the grasp closes
    where the plan says. At the full offset the grasp missed 46% of picks (session 34's collection:
    335 of 625 attempts), and the demonstrations kept were the draws that happened to be small there."""
    wins = 0
    for c in commands_for_task("pick"):
        seed = train_seed(0, COMMANDS.index(c), 0)
        probe = _Executed(ScriptedExpert(env, noise=NOISE))
        wins += run_episode(env, probe, c, seed).success
        approach = [np.abs(sent - label).max() for sent, label, seg in probe.rows if seg == 0]
        grasp = [np.abs(sent - label).max() for sent, label, seg in probe.rows if seg in (2, 3, 4)]
        assert max(approach) > 0.01, f"{c.sentence}: the hand was never moved off its plan on the way"
        assert grasp and max(grasp) == 0.0, f"{c.sentence}: an offset at the grasp or the lift ({max(grasp)} rad)"
    assert wins >= 5, f"the noisy pick expert succeeded in {wins} of 6 scenes"


def test_noise_settings_are_checked_naming_the_key():
    assert check_expert_noise(None) is None and check_expert_noise({"std": 0.0, "corr": 0.9}) is None
    assert check_expert_noise({"std": 0.02, "corr": 0.5}) == {"std": 0.02, "corr": 0.5}
    with pytest.raises(ValueError, match=r"data.expert_noise.std=0.5: use 0 \(off\) to 0.05 m"):
        check_expert_noise({"std": 0.5, "corr": 0.9}, flag="data.expert_noise")
    with pytest.raises(ValueError, match=r"expert_noise.corr=1.0: use 0 <= corr < 1"):
        check_expert_noise({"std": 0.01, "corr": 1.0})
    with pytest.raises(ValueError, match=r"give both expert_noise.std .* and expert_noise.corr"):
        check_expert_noise({"std": 0.01})
    with pytest.raises(ValueError, match="must be numbers"):
        check_expert_noise({"std": "a lot", "corr": 0.9})
    # miss is kept only when on, so a dataset of before keeps its settings; it works without the offset too
    assert check_expert_noise({"std": 0.02, "corr": 0.9, "miss": 0.0}) == {"std": 0.02, "corr": 0.9}
    assert check_expert_noise({"std": 0.0, "corr": 0.9, "miss": 0.3}) == {"std": 0.0, "corr": 0.9, "miss": 0.3}
    with pytest.raises(ValueError, match=r"data.expert_noise.miss=1.5: use 0 \(off\) to 1"):
        check_expert_noise({"std": 0.01, "corr": 0.9, "miss": 1.5}, flag="data.expert_noise")


@pytest.mark.slow
def test_a_noisy_dataset_records_its_noise_and_is_never_mixed_with_clean_demonstrations(tmp_path):
    sim = {"image_size": 32}
    bad = tmp_path / "bad"
    with pytest.raises(ValueError, match=r"expert_noise.std=-0.01"):
        collect_dataset(bad, "push", 1, 0, 1, sim, progress=False, expert_noise={"std": -0.01, "corr": 0.9})
    assert not bad.exists()  # refused before anything is written

    out = tmp_path / "push_dart"
    summary = collect_dataset(out, "push", 1, 0, 1, sim, progress=False, expert_noise=HARD)
    assert summary["complete"]
    manifest = read_manifest(out)
    assert manifest["settings"]["expert_noise"] == HARD
    first = sorted(out.glob("episode_*"))[0]
    assert read_episode(first, images=False).meta["expert_noise"] == HARD
    before = (out / MANIFEST).read_text()
    with pytest.raises(FileExistsError, match=r"expert_noise.std: 0.04 \(dataset\) vs '<unset>' \(asked\)") as e:
        collect_dataset(out, "push", 1, 0, 1, sim, progress=False)  # clean demonstrations into it
    assert f"to use it as collected, pass expert_noise.std={HARD['std']} expert_noise.corr={HARD['corr']}" in str(e.value)
    assert (out / MANIFEST).read_text() == before

    # A failed attempt leaves no episode; its failure is kept, so a later check does not run it again.
    assert summary["attempted"] > 4, "no attempt failed: pick a noise at which one does"
    again = collect_dataset(out, "push", 1, 0, 1, sim, progress=False, expert_noise=HARD)
    assert again["attempted"] == 0 and again["known_failures_skipped"] == summary["attempted"] - 4
    assert (out / MANIFEST).read_text() == before

    clean = tmp_path / "push_clean"
    collect_dataset(clean, "push", 1, 0, 1, sim, progress=False, expert_noise={"std": 0.0, "corr": 0.9})
    assert "expert_noise" not in json.loads((clean / MANIFEST).read_text())["settings"]  # std 0: a clean dataset
    # A clean dataset of before the cpu default became DART: the refusal says how to use it as it is, and that works.
    with pytest.raises(FileExistsError, match=r"pass data.expert_noise.std=0.0 data.expert_noise.corr=0.9"):
        collect_dataset(clean, "push", 1, 0, 1, sim, progress=False, expert_noise=NOISE,
                        spelling={"out": "data_root", "overwrite": "data_overwrite", "expert_noise": "data.expert_noise"})
    assert collect_dataset(clean, "push", 1, 0, 1, sim, progress=False, expert_noise={"std": 0.0, "corr": 0.9})["attempted"] == 0


def test_the_suggested_collect_command_carries_the_noise(tmp_path):
    hint = collect_command(tmp_path / "push_cpu", 60, 0, 2, NOISE)
    assert "expert_noise.std=0.02 expert_noise.corr=0.9" in hint
    assert "expert_noise" not in collect_command(tmp_path / "push_cpu", 60, 0, 2, {"std": 0.0, "corr": 0.9})


class _Held(_Executed):
    """... and whether the target is held (the world's true state) when each act is made."""

    def act(self, frame):
        held = self.expert.world.held(self.expert.world.target.uid)
        sent = super().act(frame)
        self.rows[-1] += (held,)
        return sent


def test_a_missed_grasp_closes_beside_the_object_then_the_expert_opens_and_picks_it(env):
    """expert_noise.miss: the first close is made beside the object (the sent target off the clean label
    at the close, the object not lifted), the labels then open the gripper and close it a second time,
    and the pick still succeeds. A policy cloned from demonstrations that never reopen kept its gripper
    shut after a miss (session 34: closed 174 of ~190 steps)."""
    wins = 0
    for c in commands_for_task("pick"):
        seed = train_seed(0, COMMANDS.index(c), 0)
        probe = _Held(ScriptedExpert(env, noise={**NOISE, "miss": 1.0}))
        result = run_episode(env, probe, c, seed)
        wins += result.success
        assert probe.expert.missed, c.sentence
        first_close = [row for row in probe.rows if row[2] == 3]
        off = min(np.abs(sent[:7] - label[:7]).max() for sent, label, _, _ in first_close)
        assert off > 0.02, f"{c.sentence}: the first close was sent where the label is ({off:.3f} rad)"
        grip = np.array([label[7] for _, label, _, _ in probe.rows])
        opens = int(np.sum((grip[1:] > 0.5) & (grip[:-1] <= 0.5)))
        closes = int(np.sum((grip[1:] <= 0.5) & (grip[:-1] > 0.5)))
        assert (closes, opens) == (2, 1), f"{c.sentence}: the labels close {closes} and open {opens} times"
        reopened = int(np.argmax((grip[1:] > 0.5) & (grip[:-1] <= 0.5))) + 1
        assert not any(h for *_, h in probe.rows[:reopened + 1]), f"{c.sentence}: the missed close lifted it"
    assert wins >= 5, f"the missing pick expert succeeded in {wins} of 6 scenes"
    # a scene not drawn to miss is the demonstration of before, step for step (the miss has its own stream)
    c = commands_for_task("pick")[0]
    for attempt in range(8):
        seed = train_seed(0, COMMANDS.index(c), attempt)
        half = ScriptedExpert(env, noise={**NOISE, "miss": 0.5})
        some = run_episode(env, half, c, seed, record=True)
        if not half.missed:
            before = run_episode(env, ScriptedExpert(env, noise=NOISE), c, seed, record=True)
            np.testing.assert_array_equal(some.actions, before.actions)
            break
    else:
        pytest.fail("miss 0.5 missed 8 scenes of 8")
