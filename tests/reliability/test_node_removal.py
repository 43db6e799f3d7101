"""A worker node removed from a 2-node ``ray.cluster_utils.Cluster`` mid-tournament: the
matches on it move to the remaining node and finish with the results of an unfaulted run.

Runs in a subprocess: a test session holds one local Ray instance, and a process can be
connected to one Ray cluster at a time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

# a multi-node Cluster needs nodes that advertise a reachable address, so the
# loopback-only setting of the test session (tests/conftest.py) is not passed on
CLUSTER_ENV = {k: v for k, v in os.environ.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}

SCRIPT = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import ray
    from ray.cluster_utils import Cluster
    from harness.tournament.config import TournamentConfig
    from harness.tournament.run import run_tournament

    out = Path(sys.argv[1])
    cfg = TournamentConfig.fast(rounds=3, replay=False)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    worker = cluster.add_node(num_cpus=2)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    worker_id = worker.node_id
    removed = []

    def hook(match, rnd):
        # after the first completed round; the learner actors (1 CPU each) are spread
        # over both nodes, so matches are running on the worker
        if not removed:
            cluster.remove_node(worker, allow_graceful=False)
            removed.append(match)

    faulty = run_tournament(cfg, progress=False, out_dir=out / "faulty", on_round=hook)
    alive = [n["NodeID"] for n in ray.nodes() if n["Alive"]]
    ray.shutdown()
    cluster.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    base = run_tournament(cfg, progress=False, out_dir=out / "base")
    ray.shutdown()
    print(json.dumps({"faulty": faulty.to_json(), "base": base.to_json(), "removed": removed,
                      "worker": worker_id, "alive": alive}))
""")


@pytest.mark.slow
def test_worker_node_removed_mid_tournament(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        capture_output=True,
        text=True,
        env=CLUSTER_ENV,
        timeout=1800,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert res["removed"]
    assert res["worker"] not in res["alive"]
    faulty, base = res["faulty"], res["base"]
    assert faulty["actor_faults_recovered"] >= 1  # matches were on the removed node
    assert all(m["node"] != res["worker"] for m in faulty["matches"])  # all finished elsewhere

    from tests.reliability.faults import assert_same_run, recorded

    assert_same_run(
        faulty,
        tmp_path / "faulty" / "tournament.mcap",
        base,
        recorded(tmp_path / "base" / "tournament.mcap"),
    )
