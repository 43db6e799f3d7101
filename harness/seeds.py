"""Reset seeds of a run's training data, drawn from its match seeds, and the seeds allowed."""

from __future__ import annotations

from collections.abc import Sequence

from components.evaluation import MAX_TRAIN_SEED

__all__ = ["MAX_SET_SIZE", "SEED_BLOCK", "SEED_LIMIT", "check_seeds", "pool_seeds", "trusted_seeds"]

SEED_BLOCK = 10_000
"""Match seed s owns the reset seeds ``s * SEED_BLOCK .. (s + 1) * SEED_BLOCK - 1``: its
clean pool the first half, its trusted set the second."""
MAX_SET_SIZE = SEED_BLOCK // 2
"""The largest clean pool or trusted set that fits in its half of a block."""
SEED_LIMIT = (MAX_TRAIN_SEED + 1) // SEED_BLOCK
"""Match seeds are in ``[0, SEED_LIMIT)`` = [0, 100): the last block ends at
``MAX_TRAIN_SEED`` (999 999), so every training seed stays below the evaluation seeds
(:data:`components.evaluation.EVAL_SEED_BASE`) and no two seeds share a block."""


def pool_seeds(seed: int, n: int) -> list[int]:
    """Reset seeds of a match's clean pool (the expert's data)."""
    return [seed * SEED_BLOCK + i for i in range(n)]


def trusted_seeds(seed: int, n: int) -> list[int]:
    """Reset seeds of the learner's trusted set: disjoint from every pool."""
    return [seed * SEED_BLOCK + MAX_SET_SIZE + i for i in range(n)]


def check_seeds(seeds: Sequence[int]) -> None:
    """Match seeds of a tournament or sweep: at least one, distinct, in ``[0, SEED_LIMIT)``."""
    if not seeds:
        raise ValueError("need at least one seed")
    if len(set(seeds)) != len(seeds) or any(not 0 <= int(s) < SEED_LIMIT for s in seeds):
        raise ValueError(f"seeds must be distinct and in [0, {SEED_LIMIT}), got {list(seeds)}")
