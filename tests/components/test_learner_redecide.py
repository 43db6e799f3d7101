"""The learner across the rounds of a game: re-deciding every demonstration each round,
warm and cold refits, DAgger labels through the filter (real LunarLander episodes)."""

import dataclasses
import math

import numpy as np
import pytest

from components.actor_records import RoundData
from components.attacks import ActionNoiseAttack, CostScale
from components.experts import HeuristicExpert
from components.learner import DefendedLearner
from components.learner_config import LearnerConfig

FAST = LearnerConfig(epochs=1, hidden=(16,), min_updates=50, memory="redecide", warm_updates=20)
LOOSE = (math.inf, math.inf, math.inf)


def _weights_equal(a, b) -> bool:
    return all(
        np.array_equal(x, y) for x, y in zip(a.weights().arrays, b.weights().arrays, strict=True)
    )


def _policies_equal(p, q) -> bool:
    return all(
        _weights_equal(a, b)
        for a, b in zip([p.selector, *p.policies], [q.selector, *q.policies], strict=True)
    )


def test_a_stricter_round_drops_what_a_loose_round_accepted(trusted, heuristic_pool):
    learner = DefendedLearner(trusted, FAST, seed=0)
    base = learner.policy
    first = heuristic_pool[10:14]
    _, decs0, st0 = learner.play(first, *LOOSE, round=0)
    assert all(d.accepted for d in decs0) and st0.dropped == 0
    assert not _policies_equal(learner.policy, base)  # it learned from round 0
    # round 1 rejects every partition (thresholds 0: nothing is below them)
    _, decs1, st1 = learner.play(heuristic_pool[14:16], 0.0, 0.0, 0.0, round=1)
    assert all(not d.accepted for d in decs1)
    assert st1.dropped == len(decs0) and st1.kept == 0
    # nothing accepted any more: the policy is T_C's again, no trace of round 0
    assert _policies_equal(learner.policy, base)


def test_aggregate_memory_keeps_what_it_accepted(trusted, heuristic_pool):
    learner = DefendedLearner(trusted, dataclasses.replace(FAST, memory="aggregate"), seed=0)
    base = learner.policy
    learner.play(heuristic_pool[10:14], *LOOSE, round=0)
    after0 = learner.policy
    _, decs1, st1 = learner.play(heuristic_pool[14:16], 0.0, 0.0, 0.0, round=1)
    assert all(not d.accepted for d in decs1) and st1 == type(st1)(0, 0, 0)
    assert _policies_equal(learner.policy, after0) and not _policies_equal(after0, base)


def test_earlier_demonstrations_are_decided_under_the_new_thresholds(trusted, heuristic_pool):
    """A demonstration rejected in a strict round is accepted when a later round is loose:
    the learner re-decides its whole store, not only the new demonstrations."""
    learner = DefendedLearner(trusted, FAST, seed=0)
    _, decs0, _ = learner.play(heuristic_pool[10:13], 0.0, 0.0, 0.0, round=0)
    assert not any(d.accepted for d in decs0)
    _, _, st = learner.play(heuristic_pool[13:14], *LOOSE, round=1)
    assert st.regained == len(decs0) and st.dropped == 0
    n = FAST.n_partitions
    assert len(learner.current) == 4 * n  # the three earlier demonstrations and the new one


def test_a_refit_from_base_depends_on_the_data_alone(trusted, heuristic_pool):
    """Two learners that reach the same accepted set by different histories, one through
    a round that dropped data (a refit from T_C's base), hold the same policies."""
    demos = heuristic_pool[10:14]
    a = DefendedLearner(trusted, FAST, seed=0)
    o, _ = a.scorer.score(demos)
    thr = float(np.median(o.mean(axis=1)))  # rejects about half of the demonstrations whole
    a.play(demos, *LOOSE, round=0)
    _, _, st = a.play([], math.inf, math.inf, thr, round=1)
    assert st.dropped > 0 and st.kept > 0
    b = DefendedLearner(trusted, FAST, seed=0)
    b.play(demos, math.inf, math.inf, thr, round=0)  # round 0: from T_C's policies as well
    assert a.current == b.current
    assert _policies_equal(a.policy, b.policy)


def test_restore_replays_the_rounds(trusted, heuristic_pool):
    a = DefendedLearner(trusted, FAST, seed=1)
    rounds = [
        RoundData(0, tuple(heuristic_pool[10:13]), math.inf, math.inf, math.inf),
        RoundData(1, tuple(heuristic_pool[13:15]), 0.0, 0.0, 0.0),
        RoundData(2, tuple(heuristic_pool[15:17]), math.inf, math.inf, math.inf),
    ]
    for rd in rounds:
        a.play(rd.demos, rd.o_thr, rd.f_thr, rd.demo_thr, round=rd.round)
    b = DefendedLearner(trusted, FAST, seed=1)
    b.restore(rounds)
    assert a.current == b.current and _policies_equal(a.policy, b.policy)


def test_demo_threshold_rejects_whole_demonstrations(trusted, heuristic_pool):
    learner = DefendedLearner(trusted, FAST, seed=0)
    demos = heuristic_pool[10:14]
    o, _ = learner.scorer.score(demos)
    thr = float(np.median(o.mean(axis=1)))
    decs = learner.filter(demos, math.inf, math.inf, demo_thr=thr)
    n = FAST.n_partitions
    for k in range(len(demos)):
        whole = [d.accepted for d in decs[k * n : (k + 1) * n]]
        assert whole == [bool(o[k].mean() < thr)] * n


def test_dagger_labels_pass_through_the_filter(trusted, heuristic_pool):
    """Labelled states pass the same filter as demonstrations: on the expert's own states
    (a learner whose rollouts look like T_C), the expert's honest labels are accepted
    more often than labels of which 80% are overwritten at random, and every labelled
    rollout gets a decision on each partition (none bypasses the filter).

    (On the states of a poorly trained policy's rollouts even honest labels disagree with
    T_C's policy in the same cells, and o cannot tell them from lies: see the README.)"""
    cfg = dataclasses.replace(FAST, demo_quantile=None)
    learner = DefendedLearner(trusted, cfg, seed=0)
    expert = HeuristicExpert()
    visits = heuristic_pool[20:28]
    honest = [
        t.replace(acts=np.asarray(expert.predict(t.obs[:-1]), np.int64), source="dagger")
        for t in visits
    ]
    attack = ActionNoiseAttack(scale=CostScale.fit(trusted), flip_frac=0.8)
    lying, mods = attack.apply(honest, 1.0, np.random.default_rng(0))
    assert len(mods) == len(honest)
    o_thr, f_thr = learner.default_thresholds()
    d_h = DefendedLearner(trusted, cfg, seed=0).play(honest, o_thr, f_thr, math.inf)[1]
    d_l = DefendedLearner(trusted, cfg, seed=0).play(lying, o_thr, f_thr, math.inf)[1]
    n = cfg.n_partitions
    assert len(d_h) == len(d_l) == n * len(visits)
    assert {d.traj_id for d in d_l} == {t.id for t in lying}
    assert np.mean([d.occupancy for d in d_h]) < np.mean([d.occupancy for d in d_l])
    assert np.mean([d.accepted for d in d_h]) > np.mean([d.accepted for d in d_l])


def test_dagger_rollouts_are_seeded_and_disjoint_from_training_seeds(trusted):
    from components.evaluation import EVAL_SEED_BASE

    learner = DefendedLearner(trusted, FAST, seed=3)
    seeds = learner.dagger_seeds(round=2, n=5)
    assert len(set(seeds)) == 5 and max(seeds) < EVAL_SEED_BASE
    assert seeds != DefendedLearner(trusted, FAST, seed=4).dagger_seeds(round=2, n=5)
    a = learner.rollouts(round=1, n=2)
    b = learner.rollouts(round=1, n=2)
    assert [t.seed for t in a] == [t.seed for t in b] and all(
        np.array_equal(x.obs, y.obs) for x, y in zip(a, b, strict=True)
    )


@pytest.mark.parametrize("kw", [{"memory": "forever"}, {"warm_updates": -1}])
def test_memory_config_validation(kw):
    with pytest.raises(ValueError):
        LearnerConfig(**kw)
