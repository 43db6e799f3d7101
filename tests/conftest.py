"""Shared fixtures: seeded rng, torch on one thread, small real LunarLander data."""

from __future__ import annotations

import os

os.environ.setdefault("RERUN_ANALYTICS", "false")
# a local Ray instance listens on 127.0.0.1 only (as the lfd-arena command sets up; see
# harness.cli.loopback_only); must be set before ray is imported
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

import numpy as np
import pytest
import torch


@pytest.fixture(scope="session", autouse=True)
def _torch_one_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="session", autouse=True)
def _rerun_analytics_off():
    """The rerun CLI (installed with rerun-sdk) must not send usage data from tests."""
    import shutil
    import subprocess

    exe = shutil.which("rerun")
    if exe:
        subprocess.run([exe, "analytics", "disable"], capture_output=True, timeout=60, check=False)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


@pytest.fixture(scope="session")
def heuristic_pool():
    """40 real heuristic LunarLander trajectories (seeds 0..39)."""
    from components.experts import HeuristicExpert, generate_trajectories

    return generate_trajectories(HeuristicExpert(), range(40))


@pytest.fixture(scope="session")
def ray_session():
    """One real local Ray instance (2 CPUs) for the whole test session."""
    import ray

    if not ray.is_initialized():
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            log_to_driver=False,
            address="local",
            _node_ip_address="127.0.0.1",
            logging_level="warning",
        )
    yield ray
    ray.shutdown()
