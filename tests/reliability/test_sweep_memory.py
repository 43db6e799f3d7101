"""The memory a sweep is estimated to need before it starts (harness.sweep.limits), against
what a real sweep's process tree used: ``python -m harness.bench.sweep_memory`` with every
default variant on one seed at 150 demonstrations a point (not a size the estimate's
constants were measured at: 300 and 1,000), its RSS summed over the driver and every Ray
process. In a subprocess: the bench starts its own
Ray instance, and a test session holds one."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_the_sweeps_memory_estimate_holds_on_a_real_sweep():
    args = ["--seeds", "0", "--n-trajectories", "150", "--sigmas", "0,0.54,0.81", "--json"]
    proc = subprocess.run(
        [sys.executable, "-m", "harness.bench.sweep_memory", *args],
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    print("\n" + proc.stdout)
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert 0.5 <= res["peak_mib"] / res["estimate_mib"] <= 2.0, res
