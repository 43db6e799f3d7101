"""Partition repair (components/repair.py) on real heuristic LunarLander trajectories: a
partition whose every action is wrong is rejected, the thresholds are quantiles of T_C's
held-out disagreement, the decisions are a function of the data and the seed, and a
demonstration the demonstration-level check rejects whole can keep its clean partitions."""

from __future__ import annotations

import numpy as np
import pytest

from components.attacks import OPPOSITE
from components.learner_config import LearnerConfig
from components.repair import disagreement, reference_policy, repair_decisions
from components.scoring import PartitionScorer
from components.types import Verdict, partition_bounds

FAST = LearnerConfig(epochs=5, min_updates=300)
"""Enough training (half a second a fit) for the reference to clone the expert: the test's
premise is a reference that agrees with the clean demonstrations."""


def _wrong_partition(traj, part: int, n: int):
    """``traj`` with every action of partition ``part`` replaced by its opposite."""
    b = partition_bounds(len(traj), n)
    acts = np.array(traj.acts)
    acts[b[part] : b[part + 1]] = OPPOSITE[acts[b[part] : b[part + 1]]]
    return traj.replace(acts=acts)


@pytest.fixture(scope="module")
def learner(trusted):
    """Only the scorer of a learner on T_C (its demonstration-level threshold)."""

    class _Scored:
        scorer = PartitionScorer(trusted, FAST)

    return _Scored()


@pytest.fixture(scope="module")
def repaired(learner, heuristic_pool):
    n = FAST.n_partitions
    demos = list(heuristic_pool[6:40])
    bad = {k: k % n for k in range(0, len(demos), 4)}  # every 4th demo, one partition each
    for k, part in bad.items():
        demos[k] = _wrong_partition(demos[k], part, n)
    decisions, trace = repair_decisions(demos, learner.scorer, FAST, seed=0)
    return demos, bad, decisions, trace


def test_a_partition_of_wrong_actions_is_rejected(repaired):
    """Its actions are all the opposite of the expert's, so the reference (cloned from mostly
    clean demonstrations) disagrees with nearly all of them, more than with any clean
    partition of T_C."""
    demos, bad, decisions, trace = repaired
    n = FAST.n_partitions
    by = {(d.traj_id, d.partition): d for d in decisions}
    for k, part in bad.items():
        d = by[(demos[k].id, part)]
        assert d.verdict is Verdict.REJECT and d.beta == 0.0
        assert trace.scores[-1][k, part] > trace.thresholds[-1]
    assert len(decisions) == len(demos) * n


def test_decisions_follow_the_last_fit_and_t_cs_quantile(repaired, learner):
    """Accepted with beta_hi exactly where the last fit's disagreement is at or under its
    threshold, and each threshold is the stated quantile of T_C's scores under that fit's
    reference (re-fitted here from the previous step's kept partitions)."""
    demos, _, decisions, trace = repaired
    n = FAST.n_partitions
    accepted = np.array([d.verdict is Verdict.ACCEPT_HI for d in decisions]).reshape(-1, n)
    assert (accepted == (trace.scores[-1] <= trace.thresholds[-1])).all()
    assert all(d.beta == FAST.beta_hi for d in decisions if d.verdict is Verdict.ACCEPT_HI)
    assert len(trace.thresholds) == 2
    keep = np.repeat(trace.passed_demo_check[:, None], n, axis=1)
    for step, q in enumerate((0.9, 0.95)):
        ref = reference_policy(demos, keep, learner.scorer.trusted, FAST, seed=53 + step)
        assert np.array_equal(disagreement(ref, demos, n), trace.scores[step])
        thr = float(np.quantile(disagreement(ref, learner.scorer.trusted, n), q))
        assert thr == trace.thresholds[step]
        keep = trace.kept[step]


def test_repair_is_a_function_of_the_data_and_the_seed(repaired, learner):
    demos, _, decisions, _ = repaired
    again, _ = repair_decisions(demos, learner.scorer, FAST, seed=0)
    assert again == decisions


def test_a_demonstration_rejected_whole_can_keep_its_clean_partitions(learner, heuristic_pool):
    """A demonstration over the demonstration-level threshold is rejected whole by the
    defended learner; repair re-scores its partitions, so the clean ones of such a
    demonstration are not lost when they agree with the reference."""
    n = FAST.n_partitions
    demos = list(heuristic_pool[6:40])
    demos[0] = _wrong_partition(_wrong_partition(demos[0], 0, n), 1, n)
    o, _ = learner.scorer.score(demos)
    demo_thr = learner.scorer.clean_demo_threshold()
    assert o[0].mean() >= demo_thr  # two wrong partitions: over the demonstration threshold
    decisions, trace = repair_decisions(demos, learner.scorer, FAST, seed=0)
    assert not trace.passed_demo_check[0]
    first = [d for d in decisions if d.traj_id == demos[0].id]
    assert first[0].verdict is Verdict.REJECT and first[1].verdict is Verdict.REJECT
    # the clean partitions 2..N-1 are judged on their own disagreement, not rejected whole
    assert [d.verdict is Verdict.ACCEPT_HI for d in first[2:]] == list(
        trace.scores[-1][0, 2:] <= trace.thresholds[-1]
    )
    assert any(d.verdict is Verdict.ACCEPT_HI for d in first[2:])


def test_bad_quantiles_are_refused(learner, heuristic_pool):
    with pytest.raises(ValueError, match="quantile"):
        repair_decisions(heuristic_pool[6:8], learner.scorer, FAST, seed=0, quantiles=())
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        repair_decisions(heuristic_pool[6:8], learner.scorer, FAST, seed=0, quantiles=(1.5,))
