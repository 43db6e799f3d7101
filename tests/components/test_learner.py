"""The defended learner: filter, update, DAgger, clones (components.learner)."""

import dataclasses
import inspect
import math

import numpy as np
import pytest

from components.env import rollout
from components.experts import HeuristicExpert
from components.learner import DefendedLearner
from components.referee import oracle_decisions
from components.scoring import PartitionScorer, decide
from components.types import Modification, Trajectory, Verdict, partition_bounds
from tests.components.helpers import FAST


def test_filter_produces_one_decision_per_partition(learner, heuristic_pool):
    demos = heuristic_pool[20:24]
    decs = learner.filter(demos, round=3, match="m")
    assert len(decs) == 4 * 5
    assert [(d.traj_id, d.partition) for d in decs] == [(t.id, i) for t in demos for i in range(5)]
    o_thr, f_thr = learner.default_thresholds()
    demo_thr = learner.scorer.clean_demo_threshold()
    for k, d in enumerate(decs):
        assert d.round == 3 and d.match == "m" and d.o_thr == o_thr and d.f_thr == f_thr
        whole = np.mean([e.occupancy for e in decs[5 * (k // 5) : 5 * (k // 5) + 5]]) >= demo_thr
        expected = (
            (Verdict.REJECT, 0.0)
            if whole
            else decide(d.occupancy, d.frechet, o_thr, f_thr, 1.0, 0.25)
        )
        assert (d.verdict, d.beta) == expected


def test_demo_level_check_rejects_a_wrong_demonstration_whole(trusted, heuristic_pool):
    cfg = dataclasses.replace(FAST, demo_quantile=0.9)
    learner = DefendedLearner(trusted, cfg, seed=0)
    clean = heuristic_pool[10:20]
    flipped = [t.replace(acts=(np.asarray(t.acts) + 2) % 4) for t in clean]  # every action wrong
    o_c, _ = learner.scorer.clean_scores()
    demo_thr = learner.scorer.clean_demo_threshold()
    assert demo_thr == pytest.approx(np.quantile(o_c.mean(axis=1), 0.9))
    decs = learner.filter(flipped)
    assert all(d.verdict is Verdict.REJECT and d.beta == 0.0 for d in decs)
    # explicit thresholds are Algorithm 1's per-partition rule alone
    o_thr, f_thr = learner.default_thresholds()
    explicit = learner.filter(flipped, o_thr, f_thr)
    assert [(d.verdict, d.beta) for d in explicit] == [
        decide(d.occupancy, d.frechet, o_thr, f_thr, 1.0, 0.25) for d in explicit
    ]
    # without the check, the default thresholds give the same per-partition rule
    plain = DefendedLearner(trusted, dataclasses.replace(FAST, demo_quantile=None), seed=0)
    assert plain.scorer.clean_demo_threshold() == math.inf
    assert [(d.verdict, d.beta) for d in plain.filter(flipped)] == [
        (d.verdict, d.beta) for d in explicit
    ]


def test_count_of_rejected_partitions_rejects_a_demonstration_whole(trusted, heuristic_pool):
    """``demo_max_rejected`` = 1 (the mean-occupancy threshold off, to see the count alone):
    under the default thresholds a demonstration of which the per-partition rule rejects two
    or more partitions is rejected whole, and one with at most one keeps the rule's verdicts;
    explicit thresholds alone are the rule itself; a game round (thresholds and a
    demonstration-level threshold given) counts too."""
    cfg = dataclasses.replace(FAST, demo_quantile=None, demo_max_rejected=1)
    learner = DefendedLearner(trusted, cfg, seed=0)
    clean = heuristic_pool[10:20]

    def wrong_in(t, parts):  # every action wrong inside the given partitions
        acts = np.asarray(t.acts).copy()
        b = partition_bounds(len(t), cfg.n_partitions)
        for i in parts:
            acts[b[i] : b[i + 1]] = (acts[b[i] : b[i + 1]] + 2) % 4
        return t.replace(acts=acts)

    demos = [*clean, *(wrong_in(t, (1, 3)) for t in clean), *(wrong_in(t, (2,)) for t in clean)]
    o_thr, f_thr = learner.default_thresholds()
    rule = learner.filter(demos, o_thr, f_thr)  # explicit thresholds: the rule alone
    assert [(d.verdict, d.beta) for d in rule] == [
        decide(d.occupancy, d.frechet, o_thr, f_thr, 1.0, 0.25) for d in rule
    ]
    got = learner.filter(demos)
    n = cfg.n_partitions
    whole = 0
    for k in range(len(demos)):
        mine, its_rule = got[k * n : (k + 1) * n], rule[k * n : (k + 1) * n]
        if sum(d.verdict is Verdict.REJECT for d in its_rule) > 1:
            whole += 1
            assert all(d.verdict is Verdict.REJECT and d.beta == 0.0 for d in mine)
        else:
            assert [(d.verdict, d.beta) for d in mine] == [(d.verdict, d.beta) for d in its_rule]
    # the count rejects whole some demonstration of which the rule alone keeps a part
    assert any(
        any(d.accepted for d in rule[k * n : (k + 1) * n])
        and not any(d.accepted for d in got[k * n : (k + 1) * n])
        for k in range(10, 20)
    )
    assert whole < len(demos)  # one wrong partition or none: the others are kept
    # a game round gives every threshold: the count applies there too
    _, played, _ = learner.clone().play(demos, o_thr, f_thr, math.inf)
    assert [(d.verdict, d.beta) for d in played] == [(d.verdict, d.beta) for d in got]


@pytest.mark.parametrize("bad", [-1.0, float("nan")])
def test_negative_or_nan_thresholds_rejected(learner, heuristic_pool, bad):
    with pytest.raises(ValueError, match="o_thr"):
        learner.filter(heuristic_pool[:2], bad, 1.0)


def test_accept_all_with_infinite_thresholds(learner, heuristic_pool):
    decs = learner.filter(heuristic_pool[20:22], math.inf, math.inf)
    assert all(d.verdict is Verdict.ACCEPT_HI for d in decs)


def test_update_uses_only_accepted_partitions(trusted, heuristic_pool):
    a = DefendedLearner(trusted, FAST, seed=0)
    b = DefendedLearner(trusted, FAST, seed=0)
    demos = heuristic_pool[20:23]
    decs = a.filter(demos, 0.0, 0.0)  # reject everything
    assert all(d.verdict is Verdict.REJECT for d in decs)
    a.update(demos, decs)
    for pa, pb in zip(a.policies, b.policies, strict=True):
        assert all(
            np.array_equal(x, y)
            for x, y in zip(pa.weights().arrays, pb.weights().arrays, strict=True)
        )
    decs = b.filter(demos, math.inf, math.inf)
    b.update(demos, decs)
    assert any(
        not np.array_equal(pa.weights().arrays[0], pb.weights().arrays[0])
        for pa, pb in zip(a.policies, b.policies, strict=True)
    )


def test_learner_never_receives_ground_truth():
    """The learner's entry points take demonstrations and thresholds only."""
    for fn in (
        DefendedLearner.__init__,
        DefendedLearner.filter,
        DefendedLearner.update,
        DefendedLearner.fit,
        DefendedLearner.dagger,
        PartitionScorer.score,
    ):
        params = inspect.signature(fn).parameters
        assert not any("mod" in p for p in params), fn.__qualname__
    # a modified demonstration carries no marker of its modification
    fields = {f.name for f in dataclasses.fields(Trajectory)}
    assert fields == {"obs", "acts", "rews", "id", "seed", "source", "terminated"}


@pytest.mark.parametrize("demo_quantile", [None, 0.9])
def test_dagger_labels_pass_the_filter(heuristic_pool, demo_quantile, monkeypatch):
    """With the visited states drawn like T_C's (the expert's own episodes), the scores of
    honestly labelled states are distributed like clean held-out data, which the quantile
    thresholds accept in the main; labels that are wrong at every state disagree with T_C in
    every cell, so no such partition passes the occupancy threshold: Algorithm 1's rule gives
    it at most beta_mid (when its state path alone is close to T_C's), and the
    demonstration-level check rejects it whole."""
    cfg = dataclasses.replace(FAST, demo_quantile=demo_quantile)
    expert = HeuristicExpert()
    visited = heuristic_pool[20:30]  # held out of T_C, seeds disjoint from it

    def dagger(label):
        learner = DefendedLearner(heuristic_pool[:20], cfg, seed=0)
        monkeypatch.setattr(learner, "_visits", lambda seeds, ids: visited[: len(seeds)])
        return learner.dagger(label, seeds=list(range(len(visited))))

    _, honest, labelled = dagger(expert.predict)
    _, lying, lied = dagger(lambda obs: (expert.predict(obs) + 2) % 4)
    assert [t.id for t in labelled] == [t.id for t in visited]
    for t, u, v in zip(visited, labelled, lied, strict=True):
        assert np.array_equal(u.obs, t.obs) and np.array_equal(u.acts, expert.predict(t.obs[:-1]))
        assert np.all(v.acts != u.acts)
    assert len(honest) == len(lying) == len(visited) * FAST.n_partitions
    assert np.mean([d.accepted for d in honest]) > 0.5
    assert not any(d.verdict is Verdict.ACCEPT_HI for d in lying)
    assert sum(d.beta for d in honest) > sum(d.beta for d in lying)
    if demo_quantile is not None:
        assert not any(d.accepted for d in lying)


def test_dagger_rolls_out_the_learner_and_filters_its_labels(heuristic_pool):
    """DAgger visits the states of the learner's own policy, and labels that are wrong at
    every visited state are all rejected by the filter (FAST has the demonstration-level
    check on)."""
    expert = HeuristicExpert()
    seeds = [900, 901, 902]
    honest_learner = DefendedLearner(heuristic_pool[:20], FAST, seed=0)
    policy = honest_learner.policy
    _, honest, labelled = honest_learner.dagger(expert.predict, seeds=seeds)
    _, lying, _ = DefendedLearner(heuristic_pool[:20], FAST, seed=0).dagger(
        lambda obs: (expert.predict(obs) + 2) % 4, seeds=seeds
    )
    assert labelled and [t.seed for t in labelled] == seeds[: len(labelled)]
    for t in labelled:  # the states are the learner's: its policy took every action
        reached = rollout(policy, [t.seed], source="dagger", ids=[t.id])[0]
        assert np.array_equal(reached.obs, t.obs)
    assert len(honest) == len(lying) == len(labelled) * FAST.n_partitions
    assert not any(d.accepted for d in lying)


@pytest.mark.parametrize("variant", ["defended", "oracle"])
def test_a_clone_learns_as_a_fresh_learner_and_leaves_its_source_alone(
    variant, trusted, heuristic_pool
):
    """The actors build one fresh learner per seed and clone it for each sweep point: the
    clone's policies and decisions equal those of a learner built for the point alone, and
    the source is left untouched for the next point."""
    demos = heuristic_pool[20:26]
    t = demos[0]
    mod = Modification(
        traj_id=t.id,
        attack="x",
        steps=[0, 1],
        src_steps=[-1, -1],
        old_acts=t.acts[:2],
        new_acts=(t.acts[:2] + 1) % 4,
        sigma=0.3,
        n_flips=2,
        cost=1.0,
    )

    def learn(learner):
        if variant == "defended":
            return learner.fit(demos)
        decisions = oracle_decisions(demos, [mod], FAST)
        return learner.update(demos, decisions), decisions

    base = DefendedLearner(trusted, FAST, seed=0)
    before = [a.copy() for a in base.policy.weights().arrays]
    alone, d_alone = learn(DefendedLearner(trusted, FAST, seed=0))
    shared, d_shared = learn(base.clone())
    wa = list(alone.weights().arrays)
    ws = list(shared.weights().arrays)
    assert all(np.array_equal(x, y) for x, y in zip(wa, ws, strict=True))
    key = [(d.traj_id, d.partition, d.verdict, d.beta) for d in d_alone]
    assert key == [(d.traj_id, d.partition, d.verdict, d.beta) for d in d_shared]
    after = list(base.policy.weights().arrays)
    assert all(np.array_equal(x, y) for x, y in zip(before, after, strict=True))


def _same(p, q) -> bool:
    """Whether two policies have identical weights."""
    a, b = p.weights().arrays, q.weights().arrays
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_pooled_init_fits_every_partition_from_one_policy_on_t_c_whole(trusted, heuristic_pool):
    """``partition_init="pooled"``: every full fit of the Pi_i (T_C's, then after an update)
    starts from one policy fitted first on T_C's trajectories whole, then fits partition
    i's own data with Pi_i's usual seed and schedule. Accepted data never enters that
    policy, so what the filter lets in stays in its own partition's policy."""
    from components.training import train_bc, train_bc_many

    cfg = dataclasses.replace(FAST, partition_init="pooled")
    seed, n = 3, cfg.n_partitions
    learner = DefendedLearner(trusted, cfg, seed=seed)
    trusted_data = [d.arrays() for d in learner.data]
    pooled = train_bc(
        *[np.concatenate([d[k] for d in trusted_data]) for k in range(3)],
        seed=seed * 101 + n,
        epochs=cfg.epochs,
        hidden=cfg.hidden,
        min_updates=cfg.min_updates,
    )
    assert _same(learner.pooled_policy(), pooled)

    def expected(data):
        return train_bc_many(
            data,
            [pooled] * n,
            seeds=[seed * 101 + i for i in range(n)],
            epochs=cfg.epochs,
            hidden=cfg.hidden,
            min_updates=cfg.min_updates,
        )

    plain = DefendedLearner(trusted, FAST, seed=seed)
    for got, want, own in zip(learner.base, expected(trusted_data), plain.base, strict=True):
        assert _same(got, want)
        assert not _same(got, own)
    demos = heuristic_pool[30:34]
    decisions = [
        dataclasses.replace(d, verdict=Verdict.ACCEPT_HI, beta=1.0)
        for d in learner.filter(demos, math.inf, math.inf)
    ]
    learner.update(demos, decisions)
    data = [d.arrays() for d in learner.data]
    assert sum(len(a) for a, _, _ in data) > sum(len(t) for t in trusted)  # the demos joined
    assert _same(learner.pooled_policy(), pooled)  # untouched by what was accepted
    for got, want in zip(learner.policies, expected(data), strict=True):
        assert _same(got, want)


def test_partition_init_must_be_known():
    from components.learner_config import LearnerConfig

    with pytest.raises(ValueError, match="partition_init must be one of trusted, pooled"):
        LearnerConfig(partition_init="shared")
