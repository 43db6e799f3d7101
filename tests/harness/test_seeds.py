"""Seed blocks of a run's data and the match seeds the configs accept."""

import pytest

from components.evaluation import EVAL_SEED_BASE, MAX_TRAIN_SEED
from harness.config import TournamentConfig
from harness.seeds import (
    MAX_ATTACKER_SET,
    MAX_PROBE_EPISODES,
    MAX_SET_SIZE,
    PROBE_OFFSET,
    SEED_LIMIT,
    attacker_seeds,
    check_seeds,
    pool_seeds,
    probe_seeds,
    trusted_seeds,
)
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


def test_probe_episodes_are_the_experts_own_training_seeds():
    """The best response's probe episodes lie past the largest pool a config allows and
    before the trusted set: never a pool's, a trusted set's, another seed's or an evaluation
    episode's."""
    n_pool = 4000  # TournamentConfig's bound
    TournamentConfig.fast(n_pool=n_pool)
    assert n_pool == PROBE_OFFSET
    probes = set(probe_seeds(7, MAX_PROBE_EPISODES))
    own = set(attacker_seeds(7, MAX_ATTACKER_SET))
    others = set(pool_seeds(7, n_pool)) | set(trusted_seeds(7, MAX_SET_SIZE))
    others |= set(pool_seeds(6, MAX_SET_SIZE)) | set(pool_seeds(8, MAX_SET_SIZE))
    assert len(probes) == MAX_PROBE_EPISODES and not probes & others
    # the defence-aware attacker's own clean sets: the rest of the pool's half of the block
    assert len(own) == MAX_ATTACKER_SET and not own & (others | probes)
    assert len(probes | own) == MAX_SET_SIZE - PROBE_OFFSET
    assert max(probes | own) < EVAL_SEED_BASE
    assert probe_seeds(7, 0) == []
    for bad in (0, MAX_ATTACKER_SET + 1):
        with pytest.raises(ValueError, match="own set"):
            attacker_seeds(7, bad)
    for bad in (-1, MAX_PROBE_EPISODES + 1):
        with pytest.raises(ValueError, match="probe episodes"):
            probe_seeds(7, bad)
    with pytest.raises(ValueError, match="n_pool"):
        TournamentConfig.fast(n_pool=PROBE_OFFSET + 1)


def test_development_and_confirmation_seeds_are_disjoint():
    from harness.seeds import CONFIRMATION_SEEDS, DEVELOPMENT_SEEDS, SEED_LIMIT

    dev = {s for seeds in DEVELOPMENT_SEEDS.values() for s in seeds}
    confirm = {s for seeds in CONFIRMATION_SEEDS.values() for s in seeds}
    assert not dev & confirm
    assert all(len(seeds) >= 10 for seeds in CONFIRMATION_SEEDS.values())
    assert all(0 <= s < SEED_LIMIT for s in dev | confirm)
    # the quick runs are not confirmations
    assert not set(SweepConfig().seeds) & confirm


def test_every_sweep_seed_has_its_own_evaluation_episodes():
    from components.evaluation import EVAL_SEED_BASE
    from harness.seeds import EVAL_BLOCK, sweep_eval_seeds

    a, b = sweep_eval_seeds(0, EVAL_BLOCK), sweep_eval_seeds(1, EVAL_BLOCK)
    assert len(set(a)) == len(a) == EVAL_BLOCK and not set(a) & set(b)
    assert min(a) >= EVAL_SEED_BASE
    assert sweep_eval_seeds(3, 5) == sweep_eval_seeds(3, 5)
    with pytest.raises(ValueError, match="n_eval must be in"):
        sweep_eval_seeds(0, EVAL_BLOCK + 1)
