"""Seed blocks of a run's data and the match seeds the configs accept."""

from types import SimpleNamespace

import pytest

from components.evaluation import EVAL_SEED_BASE, MAX_TRAIN_SEED, NARROW_SEEDS, eval_seeds
from components.learner import DefendedLearner
from harness.seeds import (
    EVAL_BLOCK,
    MAX_ATTACKER_SET,
    MAX_PROBE_EPISODES,
    MAX_SET_SIZE,
    PROBE_OFFSET,
    SEED_LIMIT,
    attacker_seeds,
    block_base,
    check_seeds,
    eval_offset,
    pool_seeds,
    probe_seeds,
    sweep_eval_seeds,
    trusted_seeds,
)
from harness.sweep.run import SweepConfig
from harness.tournament.config import TournamentConfig


def test_seed_blocks_are_disjoint_and_below_the_evaluation_seeds():
    n = MAX_SET_SIZE  # the largest pool and trusted set the configs allow
    assert max(pool_seeds(1, n)) < min(trusted_seeds(1, n))
    assert max(trusted_seeds(1, n)) < min(pool_seeds(2, 1))
    assert max(trusted_seeds(NARROW_SEEDS - 1, n)) == MAX_TRAIN_SEED < EVAL_SEED_BASE
    # the narrow seeds keep the layout every committed run was made with
    assert pool_seeds(7, 3) == [70_000, 70_001, 70_002]
    assert trusted_seeds(7, 2) == [75_000, 75_001]
    check_seeds([0, SEED_LIMIT - 1])
    for bad in ([SEED_LIMIT], [-1], [3, 3], []):
        with pytest.raises(ValueError, match="seed"):
            check_seeds(bad)
    for cls in (SweepConfig, TournamentConfig):
        with pytest.raises(ValueError, match=r"\[0, 4294967296\)"):
            cls.fast(seeds=(2**32,))
        assert cls.fast(seeds=(100, 2**32 - 1)).seeds == (100, 2**32 - 1)


def _ranges(seed: int) -> dict[str, set[int]]:
    """Every reset seed match seed ``seed`` can use, by what it is for."""
    n = MAX_SET_SIZE
    dagger = DefendedLearner.dagger_seeds(SimpleNamespace(seed=seed), 0, 1)[0]
    return {
        "train": set(pool_seeds(seed, n)) | set(trusted_seeds(seed, n)),
        "dagger": set(range(dagger, dagger + 100 * 1_000)),
        "eval": set(sweep_eval_seeds(seed, EVAL_BLOCK)),
        "final": {eval_seeds(1, eval_offset(seed, final=True))[0] + k for k in range(EVAL_BLOCK)},
    }


def test_wide_seeds_own_disjoint_blocks_far_from_the_narrow_ones():
    """A match seed of 100 or more (up to 2**32 - 1) draws every reset seed from its own
    blocks: none is another seed's, a narrow seed's, or one of its own other kinds; all are
    exact in a float64."""
    seeds = (0, 99, 100, 101, 123_456_789, 2**32 - 1)
    by_seed = {s: _ranges(s) for s in seeds}
    every: set[int] = set()
    for s, kinds in by_seed.items():
        for kind, values in kinds.items():
            assert not values & every, (s, kind)
            every |= values
    assert max(every) < 2**53
    # nor a tournament's per-round evaluation episodes (shared by every match seed)
    assert not set(eval_seeds(1000, 0)) & (every - by_seed[0]["eval"] - by_seed[99]["eval"])
    probes = set(probe_seeds(2**32 - 1, MAX_PROBE_EPISODES))
    own = set(attacker_seeds(2**32 - 1, MAX_ATTACKER_SET))
    assert probes | own <= set(range(block_base(2**32 - 1), block_base(2**32 - 1) + MAX_SET_SIZE))


def test_the_largest_seed_plays_real_deterministic_episodes():
    from components.experts import HeuristicExpert, generate_trajectories

    seeds = trusted_seeds(2**32 - 1, 2)
    a = generate_trajectories(HeuristicExpert(), seeds)
    b = generate_trajectories(HeuristicExpert(), seeds)
    assert [t.seed for t in a] == seeds
    assert all(len(t) > 10 for t in a)
    assert all((x.obs == y.obs).all() for x, y in zip(a, b, strict=True))
    assert a[0].obs[0].tolist() != a[1].obs[0].tolist()  # two seeds, two starts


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
