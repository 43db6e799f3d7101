"""Rows of the Fréchet kernel and the learner's scorer: 1 (kernel vs similaritymeasures),
2 (the scorer: score() at T_C = 1,000, all threads vs one) and the learner's scaling."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from components import frechet as dist
from components.learner_config import LearnerConfig
from components.scoring import PartitionScorer
from components.types import partition_bounds
from harness.bench.context import Context
from harness.bench.measure import best_of, loadavg_1min, numba_threads
from harness.bench.rows import Check, make_row
from harness.bench.sizes import PAPER_DEMOS, PAPER_TRUSTED

__all__ = [
    "frechet_inputs",
    "frechet_part",
    "row_frechet",
    "row_learner_round",
    "run_scaling",
    "slope",
]


def _random_walks(rng: np.random.Generator, k: int, n: int, d: int) -> list[np.ndarray]:
    steps = rng.normal(scale=0.05, size=(k, n, d))
    return list(rng.normal(size=(k, 1, d)) + np.cumsum(steps, axis=1))


def row_frechet(ctx: Context) -> dict[str, Any]:
    import similaritymeasures  # optional (the bench extra): without it, row 1 is an error row

    s = ctx.sizes
    n, d = s.frechet_len, s.frechet_dim
    cells = n * n
    all_threads = numba_threads()
    t0 = time.perf_counter()
    dist.warmup()
    warm = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    k = s.sm_pairs
    a = _random_walks(rng, max(k, s.kernel_queries), n, d)
    b = _random_walks(rng, max(k, s.kernel_refs), n, d)
    # baseline: similaritymeasures on k pairs (a_i, b_i)
    ctx.say(f"similaritymeasures on {k} pairs")
    sm_w, _, sm_vals = best_of(
        lambda: [similaritymeasures.frechet_dist(a[i], b[i]) for i in range(k)], 1
    )
    # ours: every query x every reference; the k baseline pairs are on its diagonal
    qf, qo = dist.pack(a[: max(k, s.kernel_queries)])
    rf, ro = dist.pack(b[: max(k, s.kernel_refs)])
    pairs = (len(qo) - 1) * (len(ro) - 1)
    res: dict[int, tuple[float, float]] = {}
    out: dict[int, np.ndarray] = {}
    for t in sorted({1, all_threads}):
        ctx.say(f"kernel, {t} thread(s), {pairs} pairs")
        w, c, m = best_of(
            lambda t=t: dist.pairwise_frechet_packed(qf, qo, rf, ro, threads=t), s.kernel_repeat
        )
        res[t], out[t] = (w, c), m
    diag = np.array([out[1][i, i] for i in range(k)])
    sm_arr = np.asarray(sm_vals, float)
    rel = float(np.max(np.abs(diag - sm_arr) / np.maximum(np.abs(sm_arr), 1e-300)))
    sm_rate = k / sm_w
    ours_rate = pairs / res[1][0]
    ns1 = res[1][0] / (pairs * cells) * 1e9
    nsall = res[all_threads][0] / (pairs * cells) * 1e9
    ns_sm = sm_w / (k * cells) * 1e9
    return make_row(
        "1",
        what=f"average-Fréchet kernel, {d}-D curves of {n} states",
        measured=ours_rate,
        baseline=sm_rate,
        unit="pairs/s",
        measured_label="components.frechet.pairwise_frechet_packed, 1 thread",
        baseline_label="similaritymeasures.frechet_dist, one call a pair",
        checks=[
            Check("ratio", ours_rate / sm_rate, ">=", 1000),
            Check("ns/cell (1 thread)", ns1, "<=", 1.5),
        ],
        timed=(
            f"wall time, best of {s.kernel_repeat}, of one batched call on {len(qo) - 1} x "
            f"{len(ro) - 1} random-walk curves (the {k} baseline pairs are its diagonal) "
            f"vs {k} similaritymeasures calls; compilation / cache load ({warm:.2f} s) excluded"
        ),
        details={
            "ns_per_cell_1_thread": ns1,
            "ns_per_cell_all_threads": nsall,
            "ns_per_cell_similaritymeasures": ns_sm,
            "all_threads": all_threads,
            "speedup_1_thread": ours_rate / sm_rate,
            "speedup_all_threads": (pairs / res[all_threads][0]) / sm_rate,
            "cpu_seconds_all_threads": res[all_threads][1],
            "wall_seconds_all_threads": res[all_threads][0],
            "cores_busy_all_threads": res[all_threads][1] / res[all_threads][0],
            "pairs_ours": pairs,
            "pairs_similaritymeasures": k,
            "cells_per_pair": cells,
            "max_rel_diff_vs_similaritymeasures": rel,
            "warmup_seconds": warm,
        },
        notes=[
            f"{ns1:.2f} ns/cell on 1 thread, {nsall:.2f} ns/cell on {all_threads} threads "
            f"({res[all_threads][1] / res[all_threads][0]:.2f} cores busy), "
            f"similaritymeasures {ns_sm:.0f} ns/cell; values agree to {rel:.1e} (relative)"
        ],
    )


def frechet_inputs(scorer, demos) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per partition index, the packed Fréchet curves of ``demos`` exactly as
    ``scorer.score`` builds them."""
    n = scorer.cfg.n_partitions
    queries: list[list[np.ndarray]] = [[] for _ in range(n)]
    for t in demos:
        b = partition_bounds(len(t), n)
        for i in range(n):
            queries[i].append(scorer.curve(t.obs[b[i] : b[i + 1]], t.acts[b[i] : b[i + 1]]))
    return [dist.pack(q) for q in queries]


def frechet_part(scorer, packed) -> list[np.ndarray]:
    """The Fréchet kernel calls of ``scorer.score`` alone (one per partition index)."""
    return [
        dist.average_frechet_packed(qf, qo, *scorer.ref_packed[i])
        for i, (qf, qo) in enumerate(packed)
    ]


def _score_times(
    ctx: Context, scorer: PartitionScorer, demos: list, all_threads: int
) -> tuple[dict[int, tuple[float, float]], float]:
    """Thread count -> (wall, CPU) seconds of ``scorer.score(demos)`` on all threads and on
    one, and the wall seconds of its Fréchet kernel calls alone on all threads."""
    s = ctx.sizes
    prev = dist.get_threads()
    timings: dict[int, tuple[float, float]] = {}
    packed = frechet_inputs(scorer, demos)
    try:
        for t in (all_threads, 1):
            ctx.say(f"score() of {len(demos)} demos on {t} thread(s)")
            dist.set_threads(t)
            w, c, _ = best_of(lambda: scorer.score(demos), s.round_repeat)
            timings[t] = (w, c)
        ctx.say("the Fréchet part of score() alone")
        dist.set_threads(all_threads)
        f_wall, _, _ = best_of(lambda: frechet_part(scorer, packed), s.round_repeat)
    finally:
        dist.set_threads(prev)
    return timings, f_wall


def _frechet_cells(scorer: PartitionScorer, demos: list) -> float:
    """The DP cells of the Fréchet kernel calls of ``scorer.score(demos)``."""
    n = scorer.cfg.n_partitions
    cells = 0
    for i in range(n):
        ref_len = np.diff(scorer.ref_packed[i][1]).astype(np.float64)
        q_len = np.array([np.diff(partition_bounds(len(t), n))[i] for t in demos], np.float64)
        cells += float(q_len.sum() * ref_len.sum())
    return cells


@dataclasses.dataclass(frozen=True)
class _PaperScale:
    """score() at the paper's sizes: the Fréchet part scaled with demonstrations x trusted
    trajectories, the rest with the demonstrations."""

    rest: float
    scale: float
    at_paper: float

    @classmethod
    def of(cls, measured: float, f_wall: float, nd: int, nt: int) -> _PaperScale:
        rest = max(0.0, measured - f_wall)
        scale = (PAPER_DEMOS * PAPER_TRUSTED) / (nd * nt)
        return cls(rest, scale, rest * PAPER_DEMOS / nd + f_wall * scale)

    @property
    def extrapolated(self) -> bool:
        return self.scale != 1.0


def _round_notes(
    timings: dict[int, tuple[float, float]],
    all_threads: int,
    f_wall: float,
    cells: float,
    paper: _PaperScale,
    nd: int,
    nt: int,
) -> list[str]:
    measured, baseline = timings[all_threads][0], timings[1][0]
    notes = [
        f"{1 / (measured / baseline):.2f}x faster on {all_threads} threads "
        f"({timings[all_threads][1] / measured:.2f} cores busy); the Fréchet kernel calls "
        f"alone take {f_wall:.2f} s ({f_wall / measured:.0%} of score(), "
        f"{f_wall / cells * 1e9:.2f} ns per DP cell over {cells:.3g} cells); the rest "
        "(curves, cells, occupancy distances) is per-demonstration Python/numpy work"
    ]
    if paper.extrapolated:
        notes.append(
            f"EXTRAPOLATED to paper scale: rest x 1000 / {nd} + Fréchet x (1000 x 1000) "
            f"/ ({nd} x {nt}) = {paper.rest:.2f} x {PAPER_DEMOS / nd:g} + {f_wall:.2f} x "
            f"{paper.scale:g} = {paper.at_paper:.1f} s"
        )
    return notes


def row_learner_round(ctx: Context) -> dict[str, Any]:
    s = ctx.sizes
    demos = ctx.heuristic("demos", s.round_demos)
    trusted = ctx.heuristic("trusted", s.round_trusted)
    ctx.say(f"PartitionScorer on {len(trusted)} trusted")
    t0 = time.perf_counter()
    scorer = PartitionScorer(trusted, LearnerConfig())
    t_init = time.perf_counter() - t0
    scorer.score(demos[:4])  # compile / load the kernels
    all_threads = numba_threads()
    timings, f_wall = _score_times(ctx, scorer, demos, all_threads)
    n = scorer.cfg.n_partitions
    cells = _frechet_cells(scorer, demos)
    measured, baseline = timings[all_threads][0], timings[1][0]
    nd, nt = len(demos), len(trusted)
    paper = _PaperScale.of(measured, f_wall, nd, nt)
    return make_row(
        "2",
        what=(
            f"the scorer: score() of {len(demos)} demonstrations x {n} partitions vs a "
            f"trusted set T_C of {len(trusted)}"
        ),
        measured=measured,
        baseline=baseline,
        unit="s",
        measured_label=f"score() on {all_threads} threads",
        baseline_label="score() on 1 thread (frechet.set_threads(1))",
        checks=[
            Check(
                "paper-scale seconds" + (" (extrapolated)" if paper.extrapolated else ""),
                paper.at_paper,
                "<=",
                30,
            )
        ],
        timed=(
            "wall time of PartitionScorer(trusted, LearnerConfig()).score(demos): for every "
            "demonstration its 5 partition curves (standardised state + 6 x local action "
            "frequencies) and state-action cells, the occupancy distance of each partition, "
            "and per partition index one average_frechet_packed call of the demonstrations' "
            "curves against the clean curves; the scorer's construction (standardisation, "
            f"CART cell tree, packing the references: {t_init:.1f} s) and the trajectory "
            "generation are not timed"
        ),
        details={
            "demos": len(demos),
            "trusted": len(trusted),
            "partitions": n,
            "seconds_all_threads": measured,
            "seconds_1_thread": baseline,
            "cpu_seconds_all_threads": timings[all_threads][1],
            "cpu_seconds_1_thread": timings[1][1],
            "threads": all_threads,
            "frechet_cells": cells,
            "scorer_init_seconds": t_init,
            "paper_scale_seconds": paper.at_paper,
            "frechet_part_seconds_all_threads": f_wall,
            "rest_seconds": paper.rest,
            "extrapolated": paper.extrapolated,
            "extrapolation_factor": paper.scale,
            "mean_demo_length": float(np.mean([len(t) for t in demos])),
            "generation": ctx.generation,
        },
        notes=_round_notes(timings, all_threads, f_wall, cells, paper, nd, nt),
    )


def slope(x: Sequence[float], y: Sequence[float]) -> float:
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def run_scaling(ctx: Context) -> dict[str, Any]:
    """Cost of ``score()`` vs the number of demonstrations and vs the partition length."""
    s = ctx.sizes
    load0 = loadavg_1min()
    trusted = ctx.heuristic("trusted", s.scaling_trusted)
    demos = ctx.heuristic("demos", max(s.scaling_demos))
    scorer = PartitionScorer(trusted, LearnerConfig())
    scorer.score(demos[:2])
    by_n = []
    for n in s.scaling_demos:
        ctx.say(f"scaling: {n} demos")
        w, _, _ = best_of(lambda n=n: scorer.score(demos[:n]), s.scaling_repeat)
        packed = frechet_inputs(scorer, demos[:n])
        fw, _, _ = best_of(lambda p=packed: frechet_part(scorer, p), s.scaling_repeat)
        by_n.append({"demos": n, "seconds": w, "frechet_seconds": fw})
    # partition length: one partition = the first L steps of each trajectory
    longest = max(s.scaling_lengths)
    need = s.scaling_length_demos
    pool_d = [t for t in ctx.heuristic("demos", int(need * 1.3) + 10) if len(t) >= longest]
    pool_t = [
        t
        for t in ctx.heuristic("trusted", int(s.scaling_length_trusted * 1.3) + 10)
        if len(t) >= longest
    ]
    pool_d, pool_t = pool_d[:need], pool_t[: s.scaling_length_trusted]
    by_len = []
    for L in s.scaling_lengths:
        ctx.say(f"scaling: partitions of {L} states")

        def cut(t, L=L):
            return t.replace(obs=t.obs[: L + 1], acts=t.acts[:L], rews=t.rews[:L])

        sc = PartitionScorer([cut(t) for t in pool_t], LearnerConfig(n_partitions=1))
        dd = [cut(t) for t in pool_d]
        sc.score(dd[:2])
        w, _, _ = best_of(lambda sc=sc, dd=dd: sc.score(dd), s.scaling_repeat)
        packed = frechet_inputs(sc, dd)
        fw, _, _ = best_of(lambda sc=sc, p=packed: frechet_part(sc, p), s.scaling_repeat)
        by_len.append({"length": L, "seconds": w, "frechet_seconds": fw})

    def slopes(points: list[dict[str, Any]], x: str) -> tuple[float, float]:
        xs = [p[x] for p in points]
        return (
            slope(xs, [p["seconds"] for p in points]),
            slope(xs, [p["frechet_seconds"] for p in points]),
        )

    slope_n, fslope_n = slopes(by_n, "demos")
    slope_l, fslope_l = slopes(by_len, "length")
    return {
        "by_demos": {
            "trusted": len(trusted),
            "partitions": 5,
            "points": by_n,
            "slope": slope_n,
            "slope_frechet": fslope_n,
            "expected": 1.0,
        },
        "by_length": {
            "demos": len(pool_d),
            "trusted": len(pool_t),
            "partitions": 1,
            "points": by_len,
            "slope": slope_l,
            "slope_frechet": fslope_l,
            "expected": 2.0,
        },
        "timed": (
            "wall time, best of "
            f"{s.scaling_repeat}, of PartitionScorer.score(demos) on all threads, and of "
            "its Fréchet kernel calls alone (the same average_frechet_packed calls on the "
            "same curves); for the length series every trajectory is cut to its first L "
            "steps and scored as one partition (n_partitions=1)"
        ),
        "loadavg": [load0, loadavg_1min()],
    }
