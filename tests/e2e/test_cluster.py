"""A tournament on a 2-node ray.cluster_utils.Cluster, compared with a single-node run.

Runs in a subprocess: a test session holds one local Ray instance, and a process can be
connected to one Ray cluster at a time.
"""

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
    import ray
    from ray.cluster_utils import Cluster
    from harness.tournament.config import TournamentConfig
    from harness.tournament.run import run_tournament
    from pathlib import Path

    out = Path(sys.argv[1])
    cfg = TournamentConfig.fast(record=False, seeds=(0, 1))
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    multi = run_tournament(cfg, progress=False, out_dir=out / "multi")
    ray.shutdown()
    cluster.shutdown()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    single = run_tournament(cfg, progress=False, out_dir=out / "single")
    ray.shutdown()
    print(json.dumps({"multi": multi.to_json()["matches"], "single": single.to_json()["matches"]}))
""")


@pytest.mark.slow
def test_two_node_cluster_matches_single_node(tmp_path):
    (tmp_path / "multi").mkdir()
    (tmp_path / "single").mkdir()
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        capture_output=True,
        text=True,
        env=CLUSTER_ENV,
        timeout=1200,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    nodes = {m["node"] for m in res["multi"]}
    assert len(nodes) == 2, nodes  # matches ran on both nodes
    for a, b in zip(res["multi"], res["single"], strict=True):
        assert a["match"] == b["match"]
        assert [h["mean_reward"] for h in a["rounds"]] == pytest.approx(
            [h["mean_reward"] for h in b["rounds"]]
        )
        assert [h["winner"] for h in a["rounds"]] == [h["winner"] for h in b["rounds"]]
