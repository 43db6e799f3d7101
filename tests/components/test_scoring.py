"""Partitions, the two distances of a partition and the decision rule (components.scoring)."""

import dataclasses
import math

import numpy as np
import pytest

from components.learner_config import LearnerConfig
from components.scoring import PartitionScorer, decide, decide_demonstration
from components.types import Verdict, partition_bounds
from tests.components.helpers import FAST


def test_n_exceeding_shortest_trajectory_is_a_clear_error(trusted):
    n = min(len(t) for t in trusted) + 1
    with pytest.raises(ValueError, match="exceeds the shortest trajectory"):
        PartitionScorer(trusted, dataclasses.replace(FAST, n_partitions=n))


@pytest.mark.parametrize(
    "o, f, verdict, beta",
    [
        (0.1, 1.0, Verdict.ACCEPT_HI, 1.0),
        (0.1, 9.0, Verdict.ACCEPT_MID, 0.25),
        (0.9, 1.0, Verdict.ACCEPT_MID, 0.25),
        (0.9, 9.0, Verdict.REJECT, 0.0),
        (0.5, 5.0, Verdict.REJECT, 0.0),
    ],  # thresholds are strict: o < o_thr
)
def test_decision_rule(o, f, verdict, beta):
    assert decide(o, f, 0.5, 5.0, 1.0, 0.25) == (verdict, beta)


@pytest.mark.parametrize(
    ("demo_thr", "expected"),
    [
        (0.41, [(Verdict.ACCEPT_HI, 1.0), (Verdict.ACCEPT_MID, 0.25), (Verdict.ACCEPT_MID, 0.25)]),
        (
            float("inf"),
            [(Verdict.ACCEPT_HI, 1.0), (Verdict.ACCEPT_MID, 0.25), (Verdict.ACCEPT_MID, 0.25)],
        ),
        (0.4, [(Verdict.REJECT, 0.0)] * 3),  # mean o = 0.4 at the threshold: rejected whole
        (0.1, [(Verdict.REJECT, 0.0)] * 3),
    ],
)
def test_decide_demonstration(demo_thr, expected):
    o, f = np.array([0.1, 0.2, 0.9]), np.array([1.0, 9.0, 1.0])
    assert decide_demonstration(o, f, 0.5, 5.0, demo_thr, 1.0, 0.25) == expected


@pytest.mark.parametrize(
    ("o", "max_rejected", "whole"),
    [
        ([0.1, 0.9, 0.2, 0.8, 0.1], None, False),  # no count: the per-partition rule
        ([0.1, 0.9, 0.2, 0.8, 0.1], 2, False),  # two rejected, two allowed
        ([0.1, 0.9, 0.2, 0.8, 0.1], 1, True),  # two rejected, one allowed: rejected whole
        ([0.1, 0.9, 0.2, 0.1, 0.1], 1, False),  # one bad partition: the others are kept
        ([0.1, 0.9, 0.2, 0.1, 0.1], 0, True),
        ([0.1, 0.1, 0.2, 0.1, 0.1], 0, False),  # nothing rejected
    ],
)
def test_decide_demonstration_counts_rejected_partitions(o, max_rejected, whole):
    """More than ``max_rejected`` partitions rejected by Algorithm 1's rule reject the
    demonstration whole; otherwise the rule's verdicts stand (ACCEPT_MID ones included)."""
    o, f = np.array(o), np.array([1.0, 9.0, 9.0, 6.0, 1.0])
    rule = [decide(oi, fi, 0.5, 5.0, 1.0, 0.25) for oi, fi in zip(o, f, strict=True)]
    got = decide_demonstration(o, f, 0.5, 5.0, math.inf, 1.0, 0.25, max_rejected=max_rejected)
    assert got == ([(Verdict.REJECT, 0.0)] * 5 if whole else rule)
    if not whole:
        assert any(v is not Verdict.REJECT for v, _ in got)


@pytest.mark.parametrize(
    "kw",
    [
        dict(n_partitions=0),
        dict(demo_max_rejected=-1),
        dict(demo_max_rejected=5),  # N = 5: a count of 5 could never be exceeded
        dict(beta_hi=-1.0),
        dict(beta_mid=float("nan")),
        dict(threshold_quantile=0.0),
        dict(cells="voronoi"),
        dict(demo_quantile=0.0),
        dict(demo_quantile=1.5),
    ],
)
def test_config_validation(kw, trusted):
    with pytest.raises(ValueError):
        cfg = LearnerConfig(**kw)
        PartitionScorer(trusted, cfg)


def test_clean_demo_scores_near_clean_and_modified_far(trusted, heuristic_pool):
    scorer = PartitionScorer(trusted, FAST)
    clean = heuristic_pool[10:20]
    flipped = [t.replace(acts=(np.asarray(t.acts) + 2) % 4) for t in clean]  # every action wrong
    o_c, f_c = scorer.score(clean)
    o_m, f_m = scorer.score(flipped)
    assert o_c.shape == (10, 5)
    assert np.median(o_m) > np.median(o_c) + 0.3
    assert np.median(f_m) > np.median(f_c)
    # identical demo of a trusted trajectory: its occupancy is the clean pool's own
    o_self, _ = scorer.score(trusted[:1])
    assert np.all(o_self < np.median(o_m))


@pytest.mark.parametrize(
    "kw",
    [
        dict(),
        dict(action_window=1),
        dict(action_window=4),
        dict(cells="grid"),
        dict(n_partitions=3),
    ],
)
def test_batched_features_equal_the_per_partition_ones(kw, trusted, heuristic_pool):
    """score() computes every partition's curve and cells in one pass over all steps; each
    must be exactly what curve() and cells() give on that partition alone (the windowed
    action frequencies stop at the partition's bounds)."""
    cfg = dataclasses.replace(FAST, **kw)
    scorer = PartitionScorer(trusted, cfg)
    # real trajectories of different lengths, one cut short so its partitions are uneven
    short = heuristic_pool[14]
    short = short.replace(obs=short.obs[:38], acts=short.acts[:37], rews=short.rews[:37])
    demos = [*heuristic_pool[10:14], short]
    batched = scorer._features(demos)
    for t, parts in zip(demos, batched, strict=True):
        b = partition_bounds(len(t), cfg.n_partitions)
        assert len(parts) == cfg.n_partitions
        for i, (curve, cells) in enumerate(parts):
            obs, acts = t.obs[b[i] : b[i + 1]], t.acts[b[i] : b[i + 1]]
            np.testing.assert_array_equal(curve, scorer.curve(obs, acts))
            np.testing.assert_array_equal(cells, scorer.cells(obs, acts))
            assert curve.flags["C_CONTIGUOUS"]
