"""Scene seeds in three disjoint ranges: demonstrations (train), validation (val) and test.

A scene is fully determined by (command, seed). Every scene seed is

    ((zigzag(base) * N_COMMANDS + command_index) * SEEDS_PER_COMMAND + episode) * 3 + range index

so its residue mod 3 is its range: no validation or test scene can ever be a
demonstration, and no scene that chose a checkpoint can be reported as a test
number, whatever the base seeds. ``zigzag`` maps any integer base (the user's
``seed=``, negative ones too) one-to-one onto 0, 1, 2, ...; within a range the
map (base, command, episode) -> seed is one-to-one.

- ``train``: collection (``collect.py``, ``data.collect_seed`` is the base);
- ``val``: the rollout callback that picks the best checkpoint, and any tuning;
- ``test``: train.py's final evaluation and ``eval.py`` (the reported numbers).
"""

from __future__ import annotations

RANGES = ("train", "val", "test")
EVAL_RANGES = ("val", "test")  # what rollouts may run on: never demonstration scenes
N_COMMANDS = 10  # room for the commands of Table 1 (a constant: adding a command moves no seed)
SEEDS_PER_COMMAND = 10_000  # room for this many episodes per command and base seed
MAX_SEED = 2**63 - 1  # torch.manual_seed and numpy take every seed up to here


def zigzag(base: int) -> int:
    """0, -1, 1, -2, 2, ... -> 0, 1, 2, 3, 4, ...: any integer as a non-negative one, one-to-one."""
    base = int(base)
    return 2 * base if base >= 0 else -2 * base - 1


_WHY = {"train": "the demonstration range: rollouts never run on it",
        "test": "the range of reported numbers: nothing is chosen on it"}


def check_range(name: str, key: str = "seed_range", allowed: tuple[str, ...] = RANGES) -> str:
    """``name`` if it is one of ``allowed``; else a clear error naming ``key`` and the choices."""
    if name not in allowed:
        why = f" is {_WHY[name]}" if name in _WHY and name in RANGES else " is not a seed range"
        raise ValueError(f"{key}={name!r}{why}; use one of: {', '.join(allowed)}")
    return name


def scene_seed(seed_range: str, base: int, command_index: int, episode: int) -> int:
    """The scene seed of ``episode`` of command ``command_index`` (index in COMMANDS) in ``seed_range``."""
    check_range(seed_range)
    if not 0 <= command_index < N_COMMANDS:
        raise ValueError(f"command index {command_index} out of range [0, {N_COMMANDS})")
    if not 0 <= episode < SEEDS_PER_COMMAND:
        raise ValueError(f"episode {episode} out of range: at most {SEEDS_PER_COMMAND} episodes per command")
    seed = ((zigzag(base) * N_COMMANDS + command_index) * SEEDS_PER_COMMAND + episode) * 3 + RANGES.index(seed_range)
    if seed > MAX_SEED:
        limit = MAX_SEED // (3 * N_COMMANDS * SEEDS_PER_COMMAND * 2)
        raise ValueError(f"base seed {base} is too large: use one with |seed| < {limit}")
    return seed


def range_of(seed: int) -> str:
    """Which range a scene seed belongs to (its residue mod 3)."""
    return RANGES[int(seed) % 3]


def train_seed(base: int, command_index: int, episode: int) -> int:
    """Seed of demonstration ``episode`` of command ``command_index`` for collection seed ``base``."""
    return scene_seed("train", base, command_index, episode)


def eval_seed(start: int, command_index: int, episode: int, seed_range: str = "test") -> int:
    """Seed of rollout ``episode`` of command ``command_index`` in ``seed_range`` (val or test)."""
    return scene_seed(check_range(seed_range, allowed=EVAL_RANGES), start, command_index, episode)
