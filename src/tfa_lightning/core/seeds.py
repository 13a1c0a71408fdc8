"""Scene seeds: training (demonstration) and evaluation seeds are disjoint by construction.

A scene is fully determined by (command, seed). Demonstrations use seeds in
``[0, EVAL_SEED_START)``; evaluation rollouts use seeds from
``EVAL_SEED_START`` up, so no evaluated scene was ever seen in training.
"""

from __future__ import annotations

EVAL_SEED_START = 1_000_000
SEEDS_PER_COMMAND = 10_000  # room for this many episodes per command and base seed


def train_seed(base: int, command_index: int, episode: int) -> int:
    """Seed of demonstration ``episode`` of command ``command_index`` for collection seed ``base``."""
    seed = base * 10 * SEEDS_PER_COMMAND + command_index * SEEDS_PER_COMMAND + episode
    if not 0 <= episode < SEEDS_PER_COMMAND or seed >= EVAL_SEED_START or seed < 0:
        raise ValueError(
            f"training seed out of range (base={base}, command={command_index}, episode={episode}): "
            f"use a base seed in [0, {EVAL_SEED_START // (10 * SEEDS_PER_COMMAND)}) "
            f"and at most {SEEDS_PER_COMMAND} episodes per command"
        )
    return seed


def eval_seed(start: int, command_index: int, episode: int) -> int:
    """Seed of evaluation ``episode`` of command ``command_index``; never a training seed."""
    if start < 0:
        raise ValueError(f"evaluation start seed must be >= 0, got {start}")
    return EVAL_SEED_START + start * 10 * SEEDS_PER_COMMAND + command_index * SEEDS_PER_COMMAND + episode


def is_eval_seed(seed: int) -> bool:
    return seed >= EVAL_SEED_START
