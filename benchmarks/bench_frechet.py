"""Speed of the discrete Fréchet kernels against ``similaritymeasures.frechet_dist``.

Run from the repository root::

    python benchmarks/bench_frechet.py                    # about 10 s on 2 cores
    python benchmarks/bench_frechet.py --json out/bench_frechet.json

Curves are smooth 8-D random walks of ``--length`` states (default 50, a LunarLander
partition). In one process it times

* ``similaritymeasures.frechet_dist`` on ``--sm-pairs`` pairs (and checks that our values
  agree with it);
* our single-pair :func:`components.frechet.frechet` on the same pairs;
* our batched kernel (:func:`components.frechet.pairwise_frechet_packed`) on
  ``--queries`` x ``--refs`` pairs, on 1 thread and on all threads;
* one paper-scale-ish :func:`components.frechet.average_frechet_packed` call
  (``--scale-queries`` x ``--scale-refs``), extrapolated linearly to
  ``--extrapolate-queries`` queries (the paper: 1000 demonstrations x 5 partitions
  against 1000 clean trajectories).

A DP cell is one (i, j) entry of the n x m table of a pair. Times are wall-clock (best of
``--repeat``) with the process CPU time beside them: on a shared machine the wall time of
the all-threads runs is only meaningful if the other cores were idle (the load average is
printed). Kernel compilation (or loading numba's cache) is timed apart and excluded.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numba

from components import frechet as dist


def random_walks(rng: np.random.Generator, k: int, n: int, d: int) -> list[np.ndarray]:
    steps = rng.normal(scale=0.05, size=(k, n, d))
    start = rng.normal(size=(k, 1, d))
    return list(start + np.cumsum(steps, axis=1))


def timed(fn: Any, repeat: int) -> tuple[float, float, Any]:
    """Best wall time over ``repeat`` runs, the CPU time of that run, the last result."""
    best_wall, best_cpu, out = float("inf"), float("inf"), None
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        if w < best_wall:
            best_wall, best_cpu = w, c
    return best_wall, best_cpu, out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=int, default=50, help="states per curve")
    ap.add_argument("--dim", type=int, default=8, help="dimension of a state")
    ap.add_argument("--sm-pairs", type=int, default=100, help="pairs timed with similaritymeasures")
    ap.add_argument("--queries", type=int, default=64, help="queries of the batched timing")
    ap.add_argument("--refs", type=int, default=1024, help="references of the batched timing")
    ap.add_argument("--scale-queries", type=int, default=500)
    ap.add_argument("--scale-refs", type=int, default=1000)
    ap.add_argument("--extrapolate-queries", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args(argv)

    import similaritymeasures

    rng = np.random.default_rng(args.seed)
    n, d = args.length, args.dim
    cells_per_pair = n * n
    all_threads = int(numba.config.NUMBA_NUM_THREADS)
    load_before = os.getloadavg()

    w0 = time.perf_counter()
    dist.warmup()
    warmup_s = time.perf_counter() - w0

    # -- similaritymeasures vs our single-pair function, same pairs
    a_list = random_walks(rng, args.sm_pairs, n, d)
    b_list = random_walks(rng, args.sm_pairs, n, d)
    sm_wall, sm_cpu, sm_vals = timed(
        lambda: [
            similaritymeasures.frechet_dist(a, b) for a, b in zip(a_list, b_list, strict=True)
        ],
        1,
    )
    one_wall, _, one_vals = timed(
        lambda: [dist.frechet(a, b) for a, b in zip(a_list, b_list, strict=True)], args.repeat
    )
    max_rel_diff = float(
        np.max(np.abs(np.array(one_vals) - np.array(sm_vals)) / np.maximum(np.abs(sm_vals), 1e-300))
    )

    # -- batched kernel, 1 thread and all threads
    qflat, qoff = dist.pack(random_walks(rng, args.queries, n, d))
    rflat, roff = dist.pack(random_walks(rng, args.refs, n, d))
    pairs = args.queries * args.refs
    batch: dict[int, tuple[float, float]] = {}
    results = {}
    for t in sorted({1, all_threads}):
        w, c, res = timed(
            lambda t=t: dist.pairwise_frechet_packed(qflat, qoff, rflat, roff, threads=t),
            args.repeat,
        )
        batch[t] = (w, c)
        results[t] = res
    same_across_threads = bool(np.array_equal(results[1], results[all_threads]))
    # spot check against the single-pair function
    spot = [
        (int(i), int(j))
        for i, j in zip(
            rng.integers(0, args.queries, 20), rng.integers(0, args.refs, 20), strict=True
        )
    ]
    spot_diff = max(
        abs(
            results[1][i, j]
            - dist.frechet(qflat[qoff[i] : qoff[i + 1]], rflat[roff[j] : roff[j + 1]])
        )
        for i, j in spot
    )

    # -- paper-scale-ish average_frechet
    sq = random_walks(rng, args.scale_queries, n, d)
    sr = random_walks(rng, args.scale_refs, n, d)
    sqf, sqo = dist.pack(sq)
    srf, sro = dist.pack(sr)
    scale_wall, scale_cpu, _ = timed(
        lambda: dist.average_frechet_packed(sqf, sqo, srf, sro, threads=all_threads), 1
    )
    scale_cells = args.scale_queries * args.scale_refs * cells_per_pair
    factor = args.extrapolate_queries / args.scale_queries
    load_after = os.getloadavg()

    def ns_cell(seconds: float, n_pairs: int) -> float:
        return seconds / (n_pairs * cells_per_pair) * 1e9

    sm_pair = sm_wall / args.sm_pairs
    figures: dict[str, Any] = {
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "numba_threads": all_threads,
            "numba_threading_layer": numba.threading_layer(),
            "loadavg_before": list(load_before),
            "loadavg_after": list(load_after),
        },
        "curve": {"length": n, "dim": d, "cells_per_pair": cells_per_pair},
        "warmup_s": warmup_s,
        "similaritymeasures": {
            "pairs": args.sm_pairs,
            "per_pair_s": sm_pair,
            "ns_per_cell": ns_cell(sm_wall, args.sm_pairs),
            "max_rel_diff_vs_ours": max_rel_diff,
        },
        "frechet_single_call": {
            "per_pair_s": one_wall / args.sm_pairs,
            "ns_per_cell": ns_cell(one_wall, args.sm_pairs),
        },
        "batched": {
            str(t): {
                "threads": t,
                "pairs": pairs,
                "wall_s": w,
                "cpu_s": c,
                "per_pair_s": w / pairs,
                "ns_per_cell_wall": ns_cell(w, pairs),
                "ns_per_cell_cpu": ns_cell(c, pairs),
                "cores_busy": c / w,
                "speedup_vs_similaritymeasures": sm_pair / (w / pairs),
            }
            for t, (w, c) in batch.items()
        },
        "batched_same_across_threads": same_across_threads,
        "batched_vs_single_max_abs_diff": float(spot_diff),
        "average_frechet_scale": {
            "queries": args.scale_queries,
            "refs": args.scale_refs,
            "threads": all_threads,
            "cells": scale_cells,
            "wall_s": scale_wall,
            "cpu_s": scale_cpu,
            "ns_per_cell_wall": scale_wall / scale_cells * 1e9,
            "extrapolated_queries": args.extrapolate_queries,
            "extrapolated_wall_s": scale_wall * factor,
            "extrapolated_cpu_s": scale_cpu * factor,
        },
    }

    b1 = figures["batched"]["1"]
    ball = figures["batched"][str(all_threads)]
    print(
        f"\nDiscrete Fréchet, {d}-D curves of {n} states ({cells_per_pair} DP cells a pair); "
        f"{all_threads} threads available, load average {load_before[0]:.2f} -> {load_after[0]:.2f}; "
        f"warm-up (compile or cache load) {warmup_s:.2f} s\n"
    )
    print(
        "| kernel | pairs | per pair | ns / DP cell (wall) | ns / DP cell (CPU) | cores busy "
        "| speed-up vs similaritymeasures |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    print(
        f"| similaritymeasures.frechet_dist | {args.sm_pairs} | {sm_pair * 1e6:.1f} µs | "
        f"{ns_cell(sm_wall, args.sm_pairs):.1f} | {ns_cell(sm_cpu, args.sm_pairs):.1f} | "
        f"{sm_cpu / sm_wall:.2f} | 1 |"
    )
    print(
        f"| distances.frechet (one call a pair) | {args.sm_pairs} | {one_wall / args.sm_pairs * 1e6:.2f} µs | "
        f"{ns_cell(one_wall, args.sm_pairs):.2f} | | | {sm_pair / (one_wall / args.sm_pairs):.0f} |"
    )
    for label, row in (("1 thread", b1), (f"{all_threads} threads", ball)):
        print(
            f"| distances batched, {label} | {pairs} | {row['per_pair_s'] * 1e6:.2f} µs | "
            f"{row['ns_per_cell_wall']:.2f} | {row['ns_per_cell_cpu']:.2f} | {row['cores_busy']:.2f} | "
            f"{row['speedup_vs_similaritymeasures']:.0f} |"
        )
    s = figures["average_frechet_scale"]
    s["cores_busy"] = s["cpu_s"] / s["wall_s"]
    print(
        f"\naverage_frechet {s['queries']} x {s['refs']} ({s['cells']:.2e} cells, {all_threads} threads): "
        f"{s['wall_s']:.2f} s wall, {s['cpu_s']:.2f} s CPU, {s['ns_per_cell_wall']:.2f} ns/cell wall, {s['cores_busy']:.2f} cores busy; "
        f"extrapolated to {s['extrapolated_queries']} x {s['refs']}: "
        f"{s['extrapolated_wall_s']:.1f} s wall ({s['extrapolated_cpu_s']:.1f} s CPU)"
    )
    print(
        f"checks: max relative difference to similaritymeasures {max_rel_diff:.1e}; "
        f"batched vs single-pair max abs difference {spot_diff:.1e}; "
        f"identical results on 1 and {all_threads} threads: {same_across_threads}"
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.json}")
    return figures


if __name__ == "__main__":
    main()
