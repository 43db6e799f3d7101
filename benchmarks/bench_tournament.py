"""Ray's overhead: the same tournament on a local Ray instance with 1 CPU and with 2 CPUs.

    python benchmarks/bench_tournament.py [--rounds 3] [--seeds 0,1]

Prints rounds per minute of each run and the ratio, side by side in one process. Results
of both runs must be identical (checked), since nothing depends on the number of CPUs.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import ray

from harness.config import TournamentConfig
from harness.tournament import run_tournament


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seeds", default="0,1")
    args = ap.parse_args()
    seeds = tuple(int(s) for s in args.seeds.split(","))
    cfg = TournamentConfig.fast(rounds=args.rounds, seeds=seeds, record=False, replay=False,
                                n_pool=40, n_demos=20, n_eval=8, min_updates=100)
    rows = []
    results = {}
    for cpus in (1, 2):
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False,
                 address="local", _node_ip_address="127.0.0.1", logging_level="warning")
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = run_tournament(cfg, progress=False, out_dir=Path(tmp))
            wall = time.perf_counter() - t0
        ray.shutdown()
        n_rounds = len(res["matches"]) * cfg.rounds
        rows.append((cpus, n_rounds, wall, n_rounds / wall * 60))
        results[cpus] = [[h["mean_reward"] for h in m["rounds"]] for m in res["matches"]]
    print(f"tournament: {len(res['matches'])} matches x {cfg.rounds} rounds; load average {os.getloadavg()}")
    print("| CPUs | rounds | wall s | rounds/min |")
    print("|---|---|---|---|")
    for cpus, n, wall, rpm in rows:
        print(f"| {cpus} | {n} | {wall:.1f} | {rpm:.2f} |")
    print(f"speed-up 2 vs 1 CPU: {rows[1][3] / rows[0][3]:.2f}x; identical results: {results[1] == results[2]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
