"""Shared fixtures: seeded rng, torch on one thread, small real LunarLander data."""

from __future__ import annotations

import os

os.environ.setdefault("RERUN_ANALYTICS", "false")

import numpy as np
import pytest
import torch


@pytest.fixture(scope="session", autouse=True)
def _torch_one_thread():
    torch.set_num_threads(1)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


@pytest.fixture(scope="session")
def heuristic_pool():
    """40 real heuristic LunarLander trajectories (seeds 0..39)."""
    from components.experts import HeuristicExpert, generate_trajectories

    return generate_trajectories(HeuristicExpert(), range(40))
