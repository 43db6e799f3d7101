"""Sampling an arm from the bandits' probabilities (components.strategies.bandits)."""

import numpy as np
import pytest

from components.strategies import (
    Exp3Sigma,
    RegretMatchingSigma,
    RegretMatchingThresholds,
)
from tests.components.strategies.helpers import (
    ev,
    lv,
)


class _EdgeRng:
    """Stands in for a Generator whose draw lands on the very top of [0, 1)."""

    def random(self):
        return 1.0


def test_sampling_never_returns_a_zero_probability_arm_at_the_edge():
    s = RegretMatchingSigma(grid=(0.0, 0.5, 1.0), explore=0.0)
    s.update(ev("expert", sigma=0.0))  # locks onto arm 0: p = [1, 0, 0]
    assert s.choose(_EdgeRng()) == 0.0
    t = RegretMatchingThresholds(grid=((0.5, 0.5), (1.0, 1.0)), explore=0.0, win_weight=1.0)
    t.update(lv("learner", scales=(0.5, 0.5)))
    assert t.choose(_EdgeRng()) == (0.5, 0.5)


def test_sampling_follows_the_probabilities():
    s = Exp3Sigma(grid=(0.0, 0.5, 1.0), gamma=0.1, eta=1.0)
    s.update(ev("expert", sigma=1.0))
    p = s.probabilities()
    rng = np.random.default_rng(5)
    draws = np.array([s.choose(rng) for _ in range(8000)])
    freq = np.array([(draws == g).mean() for g in s.grid])
    np.testing.assert_allclose(freq, p, atol=0.02)


def test_pure_bandit_regret_matching_locks_onto_first_scoring_arm():
    s = RegretMatchingSigma(grid=(0.0, 0.5, 1.0), explore=0.0)
    s.update(ev("expert", sigma=1.0))  # R = [-1, 2, -1]
    np.testing.assert_allclose(s.probabilities(), [0.0, 0.0, 1.0])
    rng = np.random.default_rng(3)
    assert {s.choose(rng) for _ in range(200)} == {1.0}  # never an arm of probability 0
    with pytest.raises(ValueError, match="probability 0"):
        s.update(ev("expert", sigma=0.0))


def test_regret_matching_uniform_without_positive_regret():
    s = RegretMatchingSigma(grid=(0.1, 0.2), explore=0.0)
    s.update(ev("learner", sigma=0.1))
    np.testing.assert_allclose(s.probabilities(), [0.5, 0.5])
