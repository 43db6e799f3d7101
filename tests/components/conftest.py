"""Fixtures of the components tests: a small trusted set, a fast learner, a reward model."""

from __future__ import annotations

import pytest

from components.learner import DefendedLearner
from components.reward_grad import RewardModel
from tests.components.helpers import FAST


@pytest.fixture(scope="session")
def trusted(heuristic_pool):
    """Six real heuristic trajectories: the trusted clean set T_C."""
    return heuristic_pool[:6]


@pytest.fixture(scope="session")
def learner(trusted):
    """A fresh :data:`FAST` learner on :func:`trusted` (tests must not update it)."""
    return DefendedLearner(trusted, FAST, seed=0)


@pytest.fixture(scope="session")
def reward_model(heuristic_pool):
    return RewardModel.fit(heuristic_pool, seed=0)
