"""Scene seeds: three disjoint ranges by construction, any integer base, clear errors."""

from __future__ import annotations

import itertools

import pytest

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.core.seeds import (
    N_COMMANDS,
    RANGES,
    SEEDS_PER_COMMAND,
    check_range,
    eval_seed,
    range_of,
    scene_seed,
    train_seed,
    zigzag,
)


def test_ranges_never_overlap_and_each_map_is_one_to_one():
    bases = [-3, -2, -1, 0, 1, 2, 9, 10, 11, 12345]
    episodes = [0, 1, 2, 57, SEEDS_PER_COMMAND - 1]
    seen: dict[int, tuple] = {}
    for r, base, ci, e in itertools.product(RANGES, bases, range(len(COMMANDS)), episodes):
        seed = scene_seed(r, base, ci, e)
        assert seed not in seen, f"{(r, base, ci, e)} and {seen[seed]} share scene seed {seed}"
        seen[seed] = (r, base, ci, e)
        assert range_of(seed) == r  # the residue mod 3 is the range, whatever the base
    # The proof for every base, not only these: zigzag is a bijection onto 0, 1, 2, ... and the
    # seed is a mixed-radix number whose last digit (base 3) is the range.
    assert sorted(zigzag(b) for b in range(-50, 50)) == list(range(100))
    assert len(COMMANDS) <= N_COMMANDS


def test_named_helpers_use_their_ranges():
    assert range_of(train_seed(0, 3, 5)) == "train"
    assert range_of(eval_seed(0, 3, 5)) == "test"  # eval's default: the reported numbers
    assert range_of(eval_seed(0, 3, 5, "val")) == "val"
    assert eval_seed(0, 3, 5, "val") != eval_seed(0, 3, 5, "test")
    # Start seeds move the scenes: another start, other scenes of the same range.
    assert {eval_seed(0, 0, e) for e in range(100)}.isdisjoint({eval_seed(1, 0, e) for e in range(100)})


@pytest.mark.parametrize("base", [10, 99, 2**31, -7])
def test_any_integer_base_works(base):
    seed = train_seed(base, 9, SEEDS_PER_COMMAND - 1)
    assert seed >= 0 and range_of(seed) == "train"


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"seed_range='train' is the demonstration range.*val, test"):
        eval_seed(0, 0, 0, "train")
    with pytest.raises(ValueError, match=r"callbacks\.rollout\.seed_range='test'.*use one of: val"):
        check_range("test", "callbacks.rollout.seed_range", ("val",))
    with pytest.raises(ValueError, match=r"seed_range='validation' is not a seed range.*train, val, test"):
        scene_seed("validation", 0, 0, 0)
    with pytest.raises(ValueError, match="episodes per command"):
        train_seed(0, 0, SEEDS_PER_COMMAND)
    with pytest.raises(ValueError, match="command index"):
        train_seed(0, N_COMMANDS, 0)
    with pytest.raises(ValueError, match="too large"):
        train_seed(10**18, 0, 0)
