"""Seed blocks of a run's data and the match seeds the configs accept."""

import pytest

from components.evaluation import EVAL_SEED_BASE, MAX_TRAIN_SEED
from harness.config import TournamentConfig
from harness.seeds import MAX_SET_SIZE, SEED_LIMIT, check_seeds, pool_seeds, trusted_seeds
from harness.sweep import SweepConfig


def test_seed_blocks_are_disjoint_and_below_the_evaluation_seeds():
    n = MAX_SET_SIZE  # the largest pool and trusted set the configs allow
    assert max(pool_seeds(1, n)) < min(trusted_seeds(1, n))
    assert max(trusted_seeds(1, n)) < min(pool_seeds(2, 1))
    assert max(trusted_seeds(SEED_LIMIT - 1, n)) == MAX_TRAIN_SEED < EVAL_SEED_BASE
    check_seeds([0, SEED_LIMIT - 1])
    for bad in ([SEED_LIMIT], [-1], [3, 3], []):
        with pytest.raises(ValueError, match="seed"):
            check_seeds(bad)
    with pytest.raises(ValueError, match=r"\[0, 100\)"):
        SweepConfig.fast(seeds=(100,))
    with pytest.raises(ValueError, match=r"\[0, 100\)"):
        TournamentConfig.fast(seeds=(100,))
    assert TournamentConfig.fast(seeds=(99,)).seeds == (99,)
