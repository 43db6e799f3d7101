"""``lfd-arena bench``: the project's performance targets, each measured against a baseline.

Every row is a ratio ``measured / baseline`` of two figures measured in the same run, in
this process (or in the worker processes it starts), side by side; no figure is typed by
hand. The targets are the project's; ``met`` says whether this run reached them.

====  ==================  ===============================================================
row   name                measured vs baseline
====  ==================  ===============================================================
1     frechet             our batched Fréchet kernel vs ``similaritymeasures.frechet_dist``
2     learner-round       ``PartitionScorer.score`` on all threads vs on one thread
3     policy-eval         a learned chained policy acting vs raw random-action stepping
4     generation          heuristic-expert trajectory generation vs raw stepping
5     tournament-cpus     tournament rounds/min on a 2-CPU vs a 1-CPU local Ray instance
6     recording           the same tournament with the MCAP recording on vs off
7     memory              peak RSS of driver + Ray processes vs the idle Ray instance
8     sweep               the paper-scale sweep (estimated from a smaller one, or run)
scal  scaling             cost of ``score()`` vs #demonstrations and vs partition length
====  ==================  ===============================================================

Usage::

    lfd-arena bench --quick --out /tmp/bq        # CI smoke run, a few minutes
    lfd-arena bench --out .                      # default mode: BENCHMARKS.md, benchmarks.json
    lfd-arena bench --only 1,3,4 --out /tmp/b    # selected rows

From Python: :func:`run_bench`. On a shared machine the timings move with the other
load; the load average is recorded before and after every row.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import io
import json
import math
import os
import platform
import shlex
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ROWS", "Sizes", "parse_rows", "register", "run_bench"]

ROWS: dict[str, str] = {
    "1": "frechet",
    "2": "learner-round",
    "3": "policy-eval",
    "4": "generation",
    "5": "tournament-cpus",
    "6": "recording",
    "7": "memory",
    "8": "sweep",
    "scaling": "learner-scaling",
}
"""Row id -> name. ``--only`` accepts either."""

OUTPUT_FILES = ("BENCHMARKS.md", "benchmarks.json", "learner_scaling.png")

PAPER_DEMOS = 1000
PAPER_TRUSTED = 1000
GIB = 1024**3
TRUSTED_SEED_BASE = 500_000
"""Trusted trajectories use reset seeds from here; demonstrations from 0."""


# --------------------------------------------------------------------------- sizes


@dataclasses.dataclass(frozen=True)
class Sizes:
    """Problem sizes of every row (the quick and default presets, or your own)."""

    # row 1
    frechet_len: int = 50
    frechet_dim: int = 8
    sm_pairs: int = 100
    kernel_queries: int = 64
    kernel_refs: int = 1024
    kernel_repeat: int = 3
    # row 2
    round_demos: int = PAPER_DEMOS
    round_trusted: int = PAPER_TRUSTED
    round_repeat: int = 1
    # row 3
    eval_trusted: int = 20
    eval_episodes: int = 50
    # rows 3 and 4
    raw_steps: int = 25_000
    step_repeat: int = 3
    # row 4
    gen_trajectories: int = 100
    # rows 5-7
    tournament: dict[str, Any] = dataclasses.field(
        default_factory=lambda: dict(rounds=4, seeds=(0, 1)))
    """Overrides of ``TournamentConfig.fast(record=False, replay=False)`` for rows 5 and 6
    (default: 8 matches x 4 rounds, so that actor start-up does not dominate)."""
    memory_default: bool = True
    """Row 7 on the default tournament config (True) or on the row-6 config (False)."""
    memory_matches: int = 2
    """Row 7: matches of the default config run (0: all of them)."""
    idle_seconds: float = 2.0
    # row 8
    sweep_small: dict[str, Any] = dataclasses.field(default_factory=lambda: dict(
        seeds=(0,), sigmas=(0.0, 0.54)))
    """Row 8: the measured smaller sweep (overrides of the paper-scale SweepConfig)."""
    # scaling
    scaling_demos: tuple[int, ...] = (50, 100, 200, 400)
    scaling_trusted: int = 200
    scaling_lengths: tuple[int, ...] = (25, 50, 100)
    scaling_length_demos: int = 200
    scaling_length_trusted: int = 200
    scaling_repeat: int = 3

    @classmethod
    def default(cls, **kw: Any) -> Sizes:
        return cls(**kw)

    @classmethod
    def quick(cls, **kw: Any) -> Sizes:
        base: dict[str, Any] = dict(
            sm_pairs=20, kernel_queries=32, kernel_refs=512, kernel_repeat=3,
            round_demos=200, round_trusted=200, round_repeat=2,
            eval_trusted=10, eval_episodes=20, raw_steps=8000, step_repeat=2,
            gen_trajectories=30,
            tournament=dict(rounds=1),
            memory_default=False, idle_seconds=1.5,
            scaling_demos=(25, 50, 100, 200), scaling_trusted=100,
            scaling_length_demos=100, scaling_length_trusted=100, scaling_repeat=2,
        )
        base.update(kw)
        return cls(**base)


# --------------------------------------------------------------------------- helpers


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    import numba

    return {
        "cpu_count": os.cpu_count(),
        "cpu_model": cpu_model(),
        "numba_threads": int(numba.config.NUMBA_NUM_THREADS),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def _best(fn: Callable[[], Any], repeat: int) -> tuple[float, float, Any]:
    """Best wall time over ``repeat`` calls, that call's process CPU time, the last result."""
    best_w, best_c, out = math.inf, math.inf, None
    for _ in range(max(1, repeat)):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        if w < best_w:
            best_w, best_c = w, c
    return best_w, best_c, out


def _clean(obj: Any) -> Any:
    """JSON-safe copy: numpy scalars and arrays to Python, NaN and inf to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


@dataclasses.dataclass
class Check:
    """One target: ``value op limit``."""

    quantity: str
    value: float | None
    op: str
    limit: float

    @property
    def met(self) -> bool | None:
        if self.value is None or not math.isfinite(self.value):
            return None
        return self.value >= self.limit if self.op == ">=" else self.value <= self.limit

    def text(self) -> str:
        return f"{self.quantity} {self.op} {self.limit:g}"

    def to_dict(self) -> dict[str, Any]:
        return {"quantity": self.quantity, "value": self.value, "op": self.op,
                "limit": self.limit, "met": self.met}


def make_row(rid: str, *, what: str, measured: float, baseline: float, unit: str,
             measured_label: str, baseline_label: str, checks: Sequence[Check], timed: str,
             details: dict[str, Any] | None = None, notes: Sequence[str] = ()) -> dict[str, Any]:
    """A result row; ``ratio`` is always ``measured / baseline``."""
    ratio = measured / baseline if baseline else math.nan
    mets = [c.met for c in checks]
    met = None if any(m is None for m in mets) else all(mets)
    return {
        "id": rid, "name": ROWS[rid], "status": "ok", "what": what,
        "measured": float(measured), "baseline": float(baseline), "unit": unit,
        "measured_label": measured_label, "baseline_label": baseline_label,
        "ratio": float(ratio),
        "target": " and ".join(c.text() for c in checks),
        "checks": [c.to_dict() for c in checks],
        "met": met,
        "timed": timed,
        "details": details or {},
        "notes": list(notes),
    }


def _empty_row(rid: str, status: str, message: str) -> dict[str, Any]:
    return {
        "id": rid, "name": ROWS[rid], "status": status, "what": _WHAT.get(rid, ROWS[rid]),
        "measured": None, "baseline": None, "unit": "", "measured_label": "", "baseline_label": "",
        "ratio": None, "target": _TARGET.get(rid, ""), "checks": [], "met": None, "timed": "",
        "details": {}, "notes": [message],
    }


_WHAT = {
    "1": "average-Fréchet kernel, 8-D curves of 50 states",
    "2": "one learner round: score() of demonstrations x 5 partitions vs the clean set",
    "3": "policy evaluation: learned chained policy acting",
    "4": "clean-trajectory generation with the heuristic expert",
    "5": "tournament throughput, 2 CPUs vs 1 CPU",
    "6": "tournament with full MCAP recording vs recording off",
    "7": "peak memory of the tournament, Ray workers included",
    "8": "paper-scale sweep wall time",
}
_TARGET = {
    "1": "ratio >= 1000 and ns/cell (1 thread) <= 1.5",
    "2": "paper-scale seconds (2 cores) <= 30",
    "3": "ratio >= 0.5",
    "4": "ratio >= 0.8",
    "5": "ratio >= 1.7",
    "6": "ratio <= 1.1",
    "7": "peak GiB <= 4",
    "8": "minutes <= 30",
}


# --------------------------------------------------------------------------- shared data


class _Context:
    """State shared by the rows of one run: generated trajectories, tournament runs."""

    def __init__(self, sizes: Sizes, quick: bool, progress: Callable[[str], None]) -> None:
        self.sizes = sizes
        self.quick = quick
        self.say = progress
        self._trajs: dict[str, list] = {"demos": [], "trusted": []}
        self.generation: dict[str, dict[str, float]] = {}
        self._tournaments: dict[tuple, dict[str, Any]] = {}
        self._uses: dict[tuple, int] = {}

    def heuristic(self, kind: str, n: int) -> list:
        """The first ``n`` heuristic trajectories of ``kind`` (demos or trusted), generated once."""
        from components.experts import HeuristicExpert, generate_trajectories

        have = self._trajs[kind]
        if len(have) < n:
            base = 0 if kind == "demos" else TRUSTED_SEED_BASE
            id_base = 0 if kind == "demos" else 2_000_000
            lo = len(have)
            self.say(f"generating {n - lo} {kind} trajectories")
            t0 = time.perf_counter()
            new = generate_trajectories(HeuristicExpert(), range(base + lo, base + n),
                                        ids=range(id_base + lo, id_base + n))
            dt = time.perf_counter() - t0
            g = self.generation.setdefault(kind, {"trajectories": 0, "steps": 0, "seconds": 0.0})
            g["trajectories"] += len(new)
            g["steps"] += sum(len(t) for t in new)
            g["seconds"] += dt
            have.extend(new)
        return have[:n]

    @staticmethod
    def _key(cfg, num_cpus: int) -> tuple:
        return (json.dumps(cfg.to_dict(), sort_keys=True), num_cpus)

    def was_reused(self, cfg, num_cpus: int) -> bool:
        """Whether the last :meth:`tournament` call for this run reused an earlier run."""
        return self._uses.get(self._key(cfg, num_cpus), 0) > 1

    def tournament(self, cfg, num_cpus: int) -> dict[str, Any]:
        """One tournament run per (config, CPUs) and bench run, shared by the rows."""
        key = self._key(cfg, num_cpus)
        self._uses[key] = self._uses.get(key, 0) + 1
        if key not in self._tournaments:
            self.say(f"tournament on {num_cpus} CPU(s), record={cfg.record}")
            self._tournaments[key] = run_local_tournament(cfg, num_cpus,
                                                          idle_seconds=self.sizes.idle_seconds)
        return self._tournaments[key]


# --------------------------------------------------------------------------- memory


def tree_memory() -> tuple[int, int, int]:
    """(sum of RSS, sum of PSS, number of processes) of this process and its descendants.

    A local Ray instance started by this process (GCS, raylet, its workers, agents) is
    made of descendants of this process. RSS counts shared pages (shared libraries, the
    object store's mmap) once per process, so its sum is an upper bound; PSS splits each
    shared page between the processes mapping it (0 where the kernel does not report it)."""
    import psutil

    me = psutil.Process()
    procs = [me]
    try:
        procs += me.children(recursive=True)
    except psutil.Error:
        pass
    rss = pss = n = 0
    for p in procs:
        try:
            info = p.memory_full_info()
        except psutil.Error:
            try:
                info = p.memory_info()
            except psutil.Error:
                continue
        rss += int(info.rss)
        pss += int(getattr(info, "pss", 0))
        n += 1
    return rss, pss, n


class MemorySampler:
    """Samples :func:`tree_memory` every ``interval`` seconds in a daemon thread."""

    def __init__(self, interval: float = 0.5) -> None:
        self.interval = interval
        self.samples: list[tuple[float, int, int, int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bench-memory", daemon=True)
        self._t0 = time.perf_counter()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                rss, pss, n = tree_memory()
                self.samples.append((time.perf_counter() - self._t0, rss, pss, n))
            except Exception:  # pragma: no cover - psutil missing or a race
                pass
            self._stop.wait(self.interval)

    def __enter__(self) -> MemorySampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def peak(self, since: float = 0.0) -> tuple[int, int, int]:
        """(peak RSS sum, processes at that sample, peak PSS sum) after ``since``."""
        pts = [(r, n) for t, r, _, n in self.samples if t >= since]
        if not pts:
            return 0, 0, 0
        rss, n = max(pts)
        return rss, n, max(p for t, _, p, _ in self.samples if t >= since)

    def now(self) -> float:
        return time.perf_counter() - self._t0


def _pinned_cores(num_cpus: int) -> set[int] | None:
    """The first ``num_cpus`` cores this process may run on (None when they cannot be
    pinned: no ``sched_setaffinity`` or fewer cores)."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    return set(cores[:num_cpus]) if len(cores) >= num_cpus else None


def run_local_tournament(cfg, num_cpus: int, *, idle_seconds: float = 2.0) -> dict[str, Any]:
    """``run_tournament`` on a fresh local Ray instance of ``num_cpus`` CPUs, with the RSS of
    the driver and every Ray process sampled every 0.5 s; ``ray.init`` / ``shutdown`` around.

    The instance is also confined to ``num_cpus`` physical cores (CPU affinity, inherited
    by every Ray process): Ray's CPU count is a scheduling label, and actors that take 0
    CPUs (experts, evaluators) would otherwise run on the other cores too."""
    import ray


    if ray.is_initialized():
        raise RuntimeError("Ray is already initialised in this process; the tournament rows "
                           "start their own local instances")
    cfg = dataclasses.replace(cfg, num_cpus=num_cpus, address="")
    pinned = _pinned_cores(num_cpus)
    saved = os.sched_getaffinity(0) if pinned is not None else None
    try:
        if pinned is not None:
            os.sched_setaffinity(0, pinned)
        return _run_local_tournament(cfg, num_cpus, idle_seconds, pinned)
    finally:
        if saved is not None:
            os.sched_setaffinity(0, saved)


def _run_local_tournament(cfg, num_cpus: int, idle_seconds: float, pinned) -> dict[str, Any]:
    import ray

    from harness.tournament import run_tournament

    t0 = time.perf_counter()
    with MemorySampler(0.5) as mem, tempfile.TemporaryDirectory(prefix="lfd-bench-") as tmp:
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                 _node_ip_address="127.0.0.1", configure_logging=True, logging_level="warning")
        try:
            t_init = time.perf_counter() - t0
            idle_from = mem.now()
            time.sleep(idle_seconds)
            idle = [r for t, r, _, _ in mem.samples if t >= idle_from]
            run_from = mem.now()
            load0 = _load()
            res = run_tournament(cfg, progress=False, out_dir=Path(tmp))
            load1 = _load()
            mcap = Path(tmp) / "tournament.mcap"
            mcap_bytes = mcap.stat().st_size if mcap.exists() else 0
        finally:
            ray.shutdown()
    peak, nproc, peak_pss = mem.peak(run_from)
    n_rounds = len(res["matches"]) * cfg.rounds
    return {
        "config": cfg.to_dict(),
        "num_cpus": num_cpus,
        "cluster_cpus": res.get("cluster_cpus"),
        "matches": len(res["matches"]),
        "rounds": n_rounds,
        "wall_seconds": float(res["wall_seconds"]),
        "rounds_per_minute": float(res["rounds_per_minute"]),
        "ray_init_seconds": t_init,
        "total_seconds": time.perf_counter() - t0,
        "idle_rss_bytes": int(np.median(idle)) if idle else 0,
        "peak_rss_bytes": int(peak),
        "peak_pss_bytes": int(peak_pss),
        "processes_at_peak": int(nproc),
        "samples": len(mem.samples),
        "recorded_messages": int(res.get("recorded_messages", 0)),
        "mcap_bytes": int(mcap_bytes),
        "loadavg": [load0, load1],
        "cores": sorted(pinned) if pinned is not None else None,
    }


# --------------------------------------------------------------------------- rows


def _random_walks(rng: np.random.Generator, k: int, n: int, d: int) -> list[np.ndarray]:
    steps = rng.normal(scale=0.05, size=(k, n, d))
    return list(rng.normal(size=(k, 1, d)) + np.cumsum(steps, axis=1))


def row_frechet(ctx: _Context) -> dict[str, Any]:
    import numba
    import similaritymeasures

    from components import frechet as dist

    s = ctx.sizes
    n, d = s.frechet_len, s.frechet_dim
    cells = n * n
    all_threads = int(numba.config.NUMBA_NUM_THREADS)
    t0 = time.perf_counter()
    dist.warmup()
    warm = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    k = s.sm_pairs
    a = _random_walks(rng, max(k, s.kernel_queries), n, d)
    b = _random_walks(rng, max(k, s.kernel_refs), n, d)
    # baseline: similaritymeasures on k pairs (a_i, b_i)
    ctx.say(f"similaritymeasures on {k} pairs")
    sm_w, _, sm_vals = _best(
        lambda: [similaritymeasures.frechet_dist(a[i], b[i]) for i in range(k)], 1)
    # ours: every query x every reference; the k baseline pairs are on its diagonal
    qf, qo = dist.pack(a[: max(k, s.kernel_queries)])
    rf, ro = dist.pack(b[: max(k, s.kernel_refs)])
    pairs = (len(qo) - 1) * (len(ro) - 1)
    res: dict[int, tuple[float, float]] = {}
    out: dict[int, np.ndarray] = {}
    for t in sorted({1, all_threads}):
        ctx.say(f"kernel, {t} thread(s), {pairs} pairs")
        w, c, m = _best(lambda t=t: dist.pairwise_frechet_packed(qf, qo, rf, ro, threads=t),
                        s.kernel_repeat)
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
        "1", what=f"average-Fréchet kernel, {d}-D curves of {n} states",
        measured=ours_rate, baseline=sm_rate, unit="pairs/s",
        measured_label="components.distances.pairwise_frechet_packed, 1 thread",
        baseline_label="similaritymeasures.frechet_dist, one call a pair",
        checks=[Check("ratio", ours_rate / sm_rate, ">=", 1000),
                Check("ns/cell (1 thread)", ns1, "<=", 1.5)],
        timed=(f"wall time, best of {s.kernel_repeat}, of one batched call on {len(qo) - 1} x "
               f"{len(ro) - 1} random-walk curves (the {k} baseline pairs are its diagonal) "
               f"vs {k} similaritymeasures calls; compilation / cache load ({warm:.2f} s) excluded"),
        details={
            "ns_per_cell_1_thread": ns1, "ns_per_cell_all_threads": nsall,
            "ns_per_cell_similaritymeasures": ns_sm, "all_threads": all_threads,
            "speedup_1_thread": ours_rate / sm_rate,
            "speedup_all_threads": (pairs / res[all_threads][0]) / sm_rate,
            "cpu_seconds_all_threads": res[all_threads][1],
            "wall_seconds_all_threads": res[all_threads][0],
            "cores_busy_all_threads": res[all_threads][1] / res[all_threads][0],
            "pairs_ours": pairs, "pairs_similaritymeasures": k, "cells_per_pair": cells,
            "max_rel_diff_vs_similaritymeasures": rel, "warmup_seconds": warm,
        },
        notes=[f"{ns1:.2f} ns/cell on 1 thread, {nsall:.2f} ns/cell on {all_threads} threads "
               f"({res[all_threads][1] / res[all_threads][0]:.2f} cores busy), "
               f"similaritymeasures {ns_sm:.0f} ns/cell; values agree to {rel:.1e} (relative)"],
    )


def frechet_inputs(scorer, demos) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per partition index, the packed Fréchet curves of ``demos`` exactly as
    ``scorer.score`` builds them."""
    from components import frechet as dist
    from components.types import partition_bounds

    n = scorer.cfg.n_partitions
    queries: list[list[np.ndarray]] = [[] for _ in range(n)]
    for t in demos:
        b = partition_bounds(len(t), n)
        for i in range(n):
            queries[i].append(scorer.curve(t.obs[b[i] : b[i + 1]], t.acts[b[i] : b[i + 1]]))
    return [dist.pack(q) for q in queries]


def frechet_part(scorer, packed) -> list[np.ndarray]:
    """The Fréchet kernel calls of ``scorer.score`` alone (one per partition index)."""
    from components import frechet as dist

    return [dist.average_frechet_packed(qf, qo, *scorer.ref_packed[i])
            for i, (qf, qo) in enumerate(packed)]


def row_learner_round(ctx: _Context) -> dict[str, Any]:
    import numba

    from components import frechet as dist
    from components.learner_config import LearnerConfig
    from components.scoring import PartitionScorer
    from components.types import partition_bounds

    s = ctx.sizes
    demos = ctx.heuristic("demos", s.round_demos)
    trusted = ctx.heuristic("trusted", s.round_trusted)
    ctx.say(f"PartitionScorer on {len(trusted)} trusted")
    t0 = time.perf_counter()
    scorer = PartitionScorer(trusted, LearnerConfig())
    t_init = time.perf_counter() - t0
    scorer.score(demos[:4])  # compile / load the kernels
    all_threads = int(numba.config.NUMBA_NUM_THREADS)
    prev = dist.get_threads()
    timings: dict[int, tuple[float, float]] = {}
    packed = frechet_inputs(scorer, demos)
    try:
        for t in (all_threads, 1):
            ctx.say(f"score() of {len(demos)} demos on {t} thread(s)")
            dist.set_threads(t)
            w, c, _ = _best(lambda: scorer.score(demos), s.round_repeat)
            timings[t] = (w, c)
        ctx.say("the Fréchet part of score() alone")
        dist.set_threads(all_threads)
        f_wall, _, _ = _best(lambda: frechet_part(scorer, packed), s.round_repeat)
    finally:
        dist.set_threads(prev)
    n = scorer.cfg.n_partitions
    cells = 0
    for i in range(n):
        ref_len = np.diff(scorer.ref_packed[i][1]).astype(np.float64)
        q_len = np.array([np.diff(partition_bounds(len(t), n))[i] for t in demos], np.float64)
        cells += float(q_len.sum() * ref_len.sum())
    measured, baseline = timings[all_threads][0], timings[1][0]
    nd, nt = len(demos), len(trusted)
    rest = max(0.0, measured - f_wall)
    scale = (PAPER_DEMOS * PAPER_TRUSTED) / (nd * nt)
    at_paper = rest * PAPER_DEMOS / nd + f_wall * scale
    extrapolated = scale != 1.0
    notes = [f"{1 / (measured / baseline):.2f}x faster on {all_threads} threads "
             f"({timings[all_threads][1] / measured:.2f} cores busy); the Fréchet kernel calls "
             f"alone take {f_wall:.2f} s ({f_wall / measured:.0%} of score(), "
             f"{f_wall / cells * 1e9:.2f} ns per DP cell over {cells:.3g} cells); the rest "
             "(curves, cells, occupancy distances) is per-demonstration Python/numpy work"]
    if extrapolated:
        notes.append(f"EXTRAPOLATED to paper scale: rest x 1000 / {nd} + Fréchet x (1000 x 1000) "
                     f"/ ({nd} x {nt}) = {rest:.2f} x {PAPER_DEMOS / nd:g} + {f_wall:.2f} x "
                     f"{scale:g} = {at_paper:.1f} s")
    return make_row(
        "2", what=(f"one learner round: {len(demos)} demonstrations x {n} partitions vs "
                   f"{len(trusted)} clean trajectories"),
        measured=measured, baseline=baseline, unit="s",
        measured_label=f"score() on {all_threads} threads",
        baseline_label="score() on 1 thread (distances.set_threads(1))",
        checks=[Check("paper-scale seconds" + (" (extrapolated)" if extrapolated else ""),
                      at_paper, "<=", 30)],
        timed=("wall time of PartitionScorer(trusted, LearnerConfig()).score(demos): for every "
               "demonstration its 5 partition curves (standardised state + 6 x local action "
               "frequencies) and state-action cells, the occupancy distance of each partition, "
               "and per partition index one average_frechet_packed call of the demonstrations' "
               "curves against the clean curves; the scorer's construction (standardisation, "
               f"CART cell tree, packing the references: {t_init:.1f} s) and the trajectory "
               "generation are not timed"),
        details={
            "demos": len(demos), "trusted": len(trusted), "partitions": n,
            "seconds_all_threads": measured, "seconds_1_thread": baseline,
            "cpu_seconds_all_threads": timings[all_threads][1], "cpu_seconds_1_thread": timings[1][1],
            "threads": all_threads, "frechet_cells": cells,
            "scorer_init_seconds": t_init, "paper_scale_seconds": at_paper,
            "frechet_part_seconds_all_threads": f_wall, "rest_seconds": rest,
            "extrapolated": extrapolated, "extrapolation_factor": scale,
            "mean_demo_length": float(np.mean([len(t) for t in demos])),
            "generation": ctx.generation,
        },
        notes=notes,
    )


def raw_step_rate(n_steps: int, seed: int = 0) -> tuple[float, int]:
    """(steps/s, steps) of ``make_env()`` stepped with uniformly random actions, reset on
    termination (or after 1000 steps)."""
    from components.env import MAX_EPISODE_STEPS, make_env

    env = make_env()
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, 4, size=n_steps)
    try:
        t0 = time.perf_counter()
        env.reset(seed=seed)
        k = 0
        ep = 0
        for i in range(n_steps):
            _, _, term, _, _ = env.step(int(acts[i]))
            k += 1
            if term or k >= MAX_EPISODE_STEPS:
                ep += 1
                env.reset(seed=seed + ep)
                k = 0
        dt = time.perf_counter() - t0
    finally:
        env.close()
    return n_steps / dt, n_steps


def _interleaved(ctx: _Context, subject: Callable[[int], tuple[float, int]], label: str
                 ) -> tuple[list[tuple[float, int]], list[tuple[float, int]]]:
    """Alternate raw stepping and ``subject`` ``step_repeat`` times: (subject runs, raw runs)."""
    subj, raw = [], []
    for r in range(ctx.sizes.step_repeat):
        ctx.say(f"raw stepping ({r + 1}/{ctx.sizes.step_repeat})")
        raw.append(raw_step_rate(ctx.sizes.raw_steps, seed=1000 + r))
        ctx.say(f"{label} ({r + 1}/{ctx.sizes.step_repeat})")
        subj.append(subject(r))
    return subj, raw


def row_policy_eval(ctx: _Context) -> dict[str, Any]:
    from components.evaluation import evaluate
    from components.learner import DefendedLearner
    from components.learner_config import LearnerConfig

    s = ctx.sizes
    trusted = ctx.heuristic("trusted", s.eval_trusted)
    ctx.say(f"DefendedLearner on {len(trusted)} trusted, epochs=1")
    import torch

    # Training is not timed; one torch thread avoids OpenMP spinning on a busy machine.
    prev_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    try:
        policy = DefendedLearner(trusted, LearnerConfig(epochs=1), seed=0).policy
    finally:
        torch.set_num_threads(prev_threads)
    t_build = time.perf_counter() - t0

    def subject(r: int) -> tuple[float, int]:
        t = time.perf_counter()
        _, eps = evaluate(policy, s.eval_episodes, offset=r * s.eval_episodes, return_episodes=True)
        dt = time.perf_counter() - t
        steps = sum(len(e) for e in eps)
        return steps / dt, steps

    subj, raw = _interleaved(ctx, subject, "policy evaluation")
    measured = max(r for r, _ in subj)
    baseline = max(r for r, _ in raw)
    return make_row(
        "3", what="policy evaluation: learned chained policy acting",
        measured=measured, baseline=baseline, unit="steps/s",
        measured_label=(f"evaluate(DefendedLearner(T_C of {len(trusted)}, LearnerConfig(epochs=1))"
                        f".policy, {s.eval_episodes} episodes)"),
        baseline_label="make_env() stepped with random actions, one env",
        checks=[Check("ratio", measured / baseline, ">=", 0.5)],
        timed=(f"best of {s.step_repeat} interleaved runs each: components.evaluation.evaluate "
               f"({s.eval_episodes} seeded episodes, lock-step batched rollout incl. resets and "
               f"trajectory assembly) vs {s.raw_steps} raw env.step calls with random actions "
               f"(resets included); building the learner ({t_build:.1f} s) not timed"),
        details={"policy_runs": subj, "raw_runs": raw, "learner_build_seconds": t_build,
                 "mean_episode_steps": float(np.mean([n for _, n in subj])) / s.eval_episodes},
    )


def row_generation(ctx: _Context) -> dict[str, Any]:
    from components.experts import HeuristicExpert, generate_trajectories

    s = ctx.sizes
    expert = HeuristicExpert()

    def subject(r: int) -> tuple[float, int]:
        seeds = range(900_000 + r * s.gen_trajectories, 900_000 + (r + 1) * s.gen_trajectories)
        t = time.perf_counter()
        trajs = generate_trajectories(expert, seeds)
        dt = time.perf_counter() - t
        steps = sum(len(x) for x in trajs)
        return steps / dt, steps

    subj, raw = _interleaved(ctx, subject, "heuristic generation")
    measured = max(r for r, _ in subj)
    baseline = max(r for r, _ in raw)
    return make_row(
        "4", what="clean-trajectory generation with the heuristic expert",
        measured=measured, baseline=baseline, unit="steps/s",
        measured_label=f"generate_trajectories(HeuristicExpert(), {s.gen_trajectories} seeds)",
        baseline_label="make_env() stepped with random actions, one env",
        checks=[Check("ratio", measured / baseline, ">=", 0.8)],
        timed=(f"best of {s.step_repeat} interleaved runs each: generate_trajectories on "
               f"{s.gen_trajectories} fresh seeds (workers=1, incl. resets and Trajectory records) "
               f"vs {s.raw_steps} raw env.step calls with random actions"),
        details={"generation_runs": subj, "raw_runs": raw},
    )


def _small_tournament(ctx: _Context, record: bool):
    from harness.config import TournamentConfig

    return TournamentConfig.fast(**{"record": False, "replay": False, **ctx.sizes.tournament,
                                    **({"record": True} if record else {})})


def row_tournament_cpus(ctx: _Context) -> dict[str, Any]:
    cfg = _small_tournament(ctx, record=False)
    one = ctx.tournament(cfg, 1)
    two = ctx.tournament(cfg, 2)
    m, b = two["rounds_per_minute"], one["rounds_per_minute"]
    return make_row(
        "5", what=f"tournament throughput ({two['matches']} matches x {cfg.rounds} rounds), "
                  "2 CPUs vs 1 CPU",
        measured=m, baseline=b, unit="rounds/min",
        measured_label="local Ray instance, num_cpus=2",
        baseline_label="local Ray instance, num_cpus=1",
        checks=[Check("ratio", m / b, ">=", 1.7)],
        timed=("rounds / wall minutes of run_tournament (from after ray.init to the end of the "
               "matches: actor start-up, every round, actor teardown); ray.init / shutdown "
               "around each run are excluded (reported in details)"),
        details={"config": {k: v for k, v in cfg.to_dict().items()
                            if v != _fast_default(k)}, "one_cpu": one, "two_cpus": two},
        notes=[f"each instance confined to its cores by CPU affinity: 1 CPU on {one['cores']}, "
               f"2 CPUs on {two['cores']} (ExpertActor and EvaluatorActor take 0 Ray CPUs and "
               "would otherwise use the second core in the 1-CPU run)",
               f"load average (1 min) during the runs: 1 CPU {one['loadavg']}, "
               f"2 CPUs {two['loadavg']}"],
    )


def _fast_default(key: str) -> Any:
    from harness.config import TournamentConfig

    return TournamentConfig.fast().to_dict().get(key)


def row_recording(ctx: _Context) -> dict[str, Any]:
    off_cfg = _small_tournament(ctx, record=False)
    on_cfg = _small_tournament(ctx, record=True)
    off = ctx.tournament(off_cfg, 2)
    on = ctx.tournament(on_cfg, 2)
    m, b = on["wall_seconds"], off["wall_seconds"]
    return make_row(
        "6", what="tournament with the full MCAP recording on vs off",
        measured=m, baseline=b, unit="s",
        measured_label="record=True (every trajectory, modification, decision, episode)",
        baseline_label="record=False, same tournament",
        checks=[Check("ratio", m / b, "<=", 1.1)],
        timed=("run_tournament wall seconds (after ray.init, incl. the recorder's final flush) "
               "on a 2-CPU local Ray instance; the Rerun .rrd replay is off in both"),
        details={"record_on": on, "record_off": off,
                 "mcap_bytes": on["mcap_bytes"], "recorded_messages": on["recorded_messages"]},
        notes=[f"{on['recorded_messages']} messages, {on['mcap_bytes'] / 1e6:.2f} MB of MCAP"]
        + (["the record-off run is row 5's 2-CPU run"] if ctx.was_reused(off_cfg, 2) else []),
    )


def row_memory(ctx: _Context, full: bool = False) -> dict[str, Any]:
    from harness.config import TournamentConfig

    s = ctx.sizes
    if s.memory_default or full:
        cfg = TournamentConfig(replay=False)
        label = "default tournament config"
        if not full and s.memory_matches:
            matches = [(e, learner) for e in cfg.expert_strategies for learner in cfg.learner_strategies]
            keep = matches[: s.memory_matches]
            cfg = dataclasses.replace(
                cfg, seeds=cfg.seeds[:1],
                expert_strategies=tuple(dict.fromkeys(e for e, _ in keep)),
                learner_strategies=tuple(dict.fromkeys(lr for _, lr in keep)))
            label = (f"default tournament config, {len(cfg.expert_strategies) * len(cfg.learner_strategies)}"
                     f" of its {len(matches) * len(TournamentConfig().seeds)} matches")
    else:
        cfg = _small_tournament(ctx, record=True)
        label = "the row-6 tournament (fast config, recording on)"
    run = ctx.tournament(cfg, 2)
    peak, idle = run["peak_rss_bytes"] / GIB, run["idle_rss_bytes"] / GIB
    notes = [f"{run['processes_at_peak']} processes at the peak; {run['samples']} samples; "
             f"peak of the PSS sum (shared pages split between processes) "
             f"{run['peak_pss_bytes'] / GIB:.2f} GiB"]
    if ctx.was_reused(cfg, 2):
        notes.append("the same tournament run as row 6 (recording on), sampled once")
    if s.memory_default and not full and s.memory_matches:
        notes.append("only some matches of the default tournament are run (--full-memory runs all "
                     "of them): at most one match per CPU is in flight (one expert and one "
                     "learner actor per slot), so the peak is set by the matches in flight, not "
                     "by their number")
    if not (s.memory_default or full):
        notes.append("quick mode: the fast config, not the default tournament")
    return make_row(
        "7", what=f"peak memory ({label}), driver + every Ray process",
        measured=peak, baseline=idle, unit="GiB",
        measured_label="peak of the RSS sum over the driver's process tree during run_tournament",
        baseline_label=f"idle local Ray instance (median over {s.idle_seconds:g} s before the run)",
        checks=[Check("peak GiB", peak, "<=", 4)],
        timed=("psutil RSS of this process and all its descendants (GCS, raylet, workers, "
               "agents), summed, sampled every 0.5 s in a thread; shared pages count once per "
               "process, so the sum is an upper bound"),
        details={"run": run, "replay": False},
        notes=notes,
    )


def _sweep_fits(cfg) -> list[str]:
    """The learner fits a sweep runs (its actors train trusted-only once per seed)."""
    fits, seen = [], set()
    for seed, _, _, learners in _sweep_jobs(cfg):
        for name in learners:
            if name == "trusted-only":
                if seed in seen:
                    continue
                seen.add(seed)
            fits.append(name)
    return fits


def row_sweep(ctx: _Context, full: bool = False) -> dict[str, Any]:
    from harness.sweep import SweepConfig, run_sweep

    small_kw = dict(ctx.sizes.sweep_small)
    full_cfg_kw = dict(n_trajectories=PAPER_DEMOS, n_eval=100, workers=2)
    with tempfile.TemporaryDirectory(prefix="lfd-bench-sweep-") as tmp:
        small = SweepConfig(**{**full_cfg_kw, **small_kw, "out": str(Path(tmp) / "small")})
        small_fits, paper = _sweep_fits(small), SweepConfig(**full_cfg_kw, out=str(Path(tmp) / "paper"))
        paper_fits = _sweep_fits(paper)
        ctx.say(f"small sweep ({len(small_fits)} learner fits)")
        t0 = time.perf_counter()
        load0 = _load()
        doc = run_sweep(small, progress=False)
        small_wall = time.perf_counter() - t0
        load1 = _load()
        per_variant: dict[str, list[float]] = {}
        for p in doc["points"]:
            if float(p["seconds"]) > 0:  # trusted-only's repeats cost nothing
                per_variant.setdefault(p["learner"], []).append(float(p["seconds"]))
        c = {v: float(np.mean(x)) for v, x in per_variant.items()}
        missing = sorted(set(paper_fits) - set(c))
        if missing:
            raise ValueError(f"the small sweep has no point of learner(s) {missing}")
        w_small = sum(c[v] for v in small_fits)
        w_full = sum(c[v] for v in paper_fits)
        n_factor = paper.n_trajectories / small.n_trajectories
        estimate = small_wall * w_full / w_small * n_factor
        details = {
            "small_config": _clean({**dataclasses.asdict(small), "out": "<tmp>/small"}),
            "paper_config": _clean({**dataclasses.asdict(paper), "out": "<tmp>/paper"}),
            "small_wall_seconds": small_wall, "small_fits": len(small_fits),
            "paper_fits": len(paper_fits), "seconds_per_fit_by_learner": c,
            "W_small": w_small, "W_full": w_full, "trajectory_factor": n_factor,
            "estimate_seconds": estimate, "loadavg_small": [load0, load1],
        }
        formula = ("T_paper ~ T_small x (W_paper / W_small)"
                   + (" x (n_paper / n_small)" if n_factor != 1 else "")
                   + f" = {small_wall:.0f} s x ({w_full:.0f} / {w_small:.0f})"
                   + (f" x {n_factor:g}" if n_factor != 1 else "")
                   + f" = {estimate / 60:.1f} min, where W sums over a sweep's learner fits "
                   f"the mean measured seconds (train + evaluate {small.n_eval} episodes, inside the actors) "
                   f"of that learner variant in the small sweep ({', '.join(f'{v} {x:.1f} s' for v, x in c.items())}); "
                   f"{len(small_fits)} fits measured, {len(paper_fits)} in the paper-scale sweep "
                   "(trusted-only once per seed); both with 2 learner actors")
        if not full:
            return make_row(
                "8", what=("paper-scale sweep (1000 trajectories, 6 sigmas, 4 learner variants, "
                           "3 seeds, 100 evaluation episodes) - EXTRAPOLATED"),
                measured=estimate / 60, baseline=small_wall / 60, unit="min",
                measured_label="EXTRAPOLATION of the paper-scale sweep's wall time",
                baseline_label=f"measured wall time of the small sweep ({len(small_fits)} fits)",
                checks=[Check("minutes (extrapolated)", estimate / 60, "<=", 30)],
                timed=("wall time of run_sweep (starting the actors, data generation, the "
                       f"attacks, training, evaluation, report and recording) of the small sweep "
                       f"({small.n_trajectories} trajectories, seeds {list(small.seeds)}, sigmas "
                       f"{list(small.sigmas)}, the 4 learner variants, the 4 cost attacks, 100 "
                       "evaluation episodes); --full-sweep runs the real one"),
                details=details,
                notes=[formula, "the small sweep's fixed costs (starting the actors, a seed's "
                       "pool and reward model) are scaled with the fits, so the estimate leans high"]
                + ([] if n_factor == 1 else [f"the small sweep uses {small.n_trajectories} "
                                             "trajectories per point, the paper scale "
                                             f"{paper.n_trajectories}: scaled linearly"]),
            )
        ctx.say("paper-scale sweep (long)")
        t0 = time.perf_counter()
        run_sweep(paper, progress=False)
        real = time.perf_counter() - t0
        details["paper_wall_seconds"] = real
        return make_row(
            "8", what=("paper-scale sweep (1000 trajectories, 6 sigmas, 4 learner variants, "
                       "3 seeds, 100 evaluation episodes, and the 4 cost attacks), RUN"),
            measured=real / 60, baseline=estimate / 60, unit="min",
            measured_label="measured wall time of the paper-scale sweep",
            baseline_label="its extrapolation from the small sweep",
            checks=[Check("minutes", real / 60, "<=", 30)],
            timed="wall time of run_sweep at paper scale, everything included (recording too)",
            details=details, notes=[formula],
        )


def _sweep_jobs(cfg) -> list[tuple[int, float, str, tuple[str, ...]]]:
    from harness import sweep

    return sweep._jobs(cfg)


# --------------------------------------------------------------------------- scaling


def _slope(x: Sequence[float], y: Sequence[float]) -> float:
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def run_scaling(ctx: _Context) -> dict[str, Any]:
    """Cost of ``score()`` vs the number of demonstrations and vs the partition length."""
    from components.learner_config import LearnerConfig
    from components.scoring import PartitionScorer

    s = ctx.sizes
    load0 = _load()
    trusted = ctx.heuristic("trusted", s.scaling_trusted)
    demos = ctx.heuristic("demos", max(s.scaling_demos))
    scorer = PartitionScorer(trusted, LearnerConfig())
    scorer.score(demos[:2])
    by_n = []
    for n in s.scaling_demos:
        ctx.say(f"scaling: {n} demos")
        w, _, _ = _best(lambda n=n: scorer.score(demos[:n]), s.scaling_repeat)
        packed = frechet_inputs(scorer, demos[:n])
        fw, _, _ = _best(lambda p=packed: frechet_part(scorer, p), s.scaling_repeat)
        by_n.append({"demos": n, "seconds": w, "frechet_seconds": fw})
    # partition length: one partition = the first L steps of each trajectory
    longest = max(s.scaling_lengths)
    need = s.scaling_length_demos
    pool_d = [t for t in ctx.heuristic("demos", int(need * 1.3) + 10) if len(t) >= longest]
    pool_t = [t for t in ctx.heuristic("trusted", int(s.scaling_length_trusted * 1.3) + 10)
              if len(t) >= longest]
    pool_d, pool_t = pool_d[:need], pool_t[: s.scaling_length_trusted]
    by_len = []
    for L in s.scaling_lengths:
        ctx.say(f"scaling: partitions of {L} states")

        def cut(t, L=L):
            return t.replace(obs=t.obs[: L + 1], acts=t.acts[:L], rews=t.rews[:L])

        sc = PartitionScorer([cut(t) for t in pool_t], LearnerConfig(n_partitions=1))
        dd = [cut(t) for t in pool_d]
        sc.score(dd[:2])
        w, _, _ = _best(lambda sc=sc, dd=dd: sc.score(dd), s.scaling_repeat)
        packed = frechet_inputs(sc, dd)
        fw, _, _ = _best(lambda sc=sc, p=packed: frechet_part(sc, p), s.scaling_repeat)
        by_len.append({"length": L, "seconds": w, "frechet_seconds": fw})

    def slopes(points: list[dict[str, Any]], x: str) -> tuple[float, float]:
        xs = [p[x] for p in points]
        return (_slope(xs, [p["seconds"] for p in points]),
                _slope(xs, [p["frechet_seconds"] for p in points]))

    slope_n, fslope_n = slopes(by_n, "demos")
    slope_l, fslope_l = slopes(by_len, "length")
    return {
        "by_demos": {"trusted": len(trusted), "partitions": 5, "points": by_n,
                     "slope": slope_n, "slope_frechet": fslope_n, "expected": 1.0},
        "by_length": {"demos": len(pool_d), "trusted": len(pool_t), "partitions": 1,
                      "points": by_len, "slope": slope_l, "slope_frechet": fslope_l,
                      "expected": 2.0},
        "timed": ("wall time, best of "
                  f"{s.scaling_repeat}, of PartitionScorer.score(demos) on all threads, and of "
                  "its Fréchet kernel calls alone (the same average_frechet_packed calls on the "
                  "same curves); for the length series every trajectory is cut to its first L "
                  "steps and scored as one partition (n_partitions=1)"),
        "loadavg": [load0, _load()],
    }


def plot_scaling(scaling: dict[str, Any]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter

    fig = Figure(figsize=(9, 3.6))
    for ax, key, xkey, xlabel in (
        (fig.add_subplot(1, 2, 1), "by_demos", "demos", "demonstrations"),
        (fig.add_subplot(1, 2, 2), "by_length", "length", "states per partition"),
    ):
        part = scaling[key]
        x = np.array([p[xkey] for p in part["points"]], float)
        xs = np.geomspace(x.min(), x.max(), 20)
        for ykey, label, color in (("seconds", "score()", "C0"),
                                   ("frechet_seconds", "Fréchet kernel calls", "C1")):
            if not all(ykey in p for p in part["points"]):
                continue
            y = np.array([p[ykey] for p in part["points"]], float)
            k, c = np.polyfit(np.log(x), np.log(y), 1)
            ax.loglog(x, y, "o", color=color)
            ax.loglog(xs, np.exp(c) * xs**k, "-", color=color, label=f"{label}: slope {k:.2f}")
        ax.set_title(f"expected slope ~{part['expected']:g}", fontsize=9)
        ax.xaxis.set_major_locator(FixedLocator(x))
        ax.xaxis.set_major_formatter(FixedFormatter([f"{v:g}" for v in x]))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xlabel)
        ax.set_ylabel("seconds")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Learner cost (PartitionScorer.score)", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


# --------------------------------------------------------------------------- report


def _fmt(v: float | None, unit: str = "") -> str:
    if v is None:
        return "-"
    a = abs(v)
    if a != 0 and (a >= 1e5 or a < 1e-2):
        s = f"{v:.3g}"
    elif a >= 100:
        s = f"{v:.0f}"
    elif a >= 10:
        s = f"{v:.1f}"
    else:
        s = f"{v:.3g}"
    return f"{s} {unit}".strip()


def _met(m: bool | None) -> str:
    return {True: "yes", False: "NO", None: "-"}[m]


def table_lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    out = ["| # | what | measured | baseline | ratio | target | met? | load 1-min before -> after |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] != "ok":
            out.append(f"| {r['id']} | {r['what']} | {r['status']} | | | {r['target']} | - | "
                       f"{_loads(r)} |")
            continue
        out.append(
            f"| {r['id']} | {r['what']} | {_fmt(r['measured'], r['unit'])} ({r['measured_label']}) | "
            f"{_fmt(r['baseline'], r['unit'])} ({r['baseline_label']}) | {r['ratio']:.3g} | "
            f"{r['target']} | {_met(r['met'])} | {_loads(r)} |")
    return out


def _loads(r: dict[str, Any]) -> str:
    la = r.get("loadavg") or [None, None]
    return f"{la[0]} -> {la[1]}"


def console_table(rows: Sequence[dict[str, Any]]) -> str:
    head = ("#", "what", "measured", "baseline", "ratio", "target", "met?", "load")
    lines = [head]
    for r in rows:
        ok = r["status"] == "ok"
        lines.append((
            r["id"], r["name"],
            _fmt(r["measured"], r["unit"]) if ok else r["status"],
            _fmt(r["baseline"], r["unit"]) if ok else "",
            f"{r['ratio']:.3g}" if ok else "",
            r["target"], _met(r["met"]), _loads(r),
        ))
    widths = [max(len(str(line[i])) for line in lines) for i in range(len(head))]
    return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
                     for line in lines)


def markdown(doc: dict[str, Any], with_plot: bool) -> str:
    m = doc["machine"]
    lines = [
        "# Benchmarks",
        "",
        f"Generated by `{doc['command']}` on {doc['date']} ({doc['mode']} mode, "
        f"{doc['wall_seconds']:.0f} s in all).",
        "",
        f"Machine: {m['cpu_count']} CPUs ({m['cpu_model']}), numba threads {m['numba_threads']}, "
        f"Python {m['python']}, {m['platform']}. Load average (1, 5, 15 min) at the start "
        f"{doc['loadavg_start']}, at the end {doc['loadavg_end']}. The machine may be shared "
        "with other work: timings move with the load, which is given beside every row.",
        "",
        "Every row is a ratio `measured / baseline` of two figures measured in this run, side "
        "by side in the same process (or the worker processes it starts); nothing is typed "
        "by hand. `met?` compares this run's figures with the project's targets.",
        "",
        *table_lines(doc["rows"]),
        "",
        "## Rows in detail",
        "",
    ]
    for r in doc["rows"]:
        lines.append(f"### {r['id']}. {r['what']}")
        lines.append("")
        if r["status"] == "ok":
            lines.append(f"- measured: **{_fmt(r['measured'], r['unit'])}**, {r['measured_label']}")
            lines.append(f"- baseline: **{_fmt(r['baseline'], r['unit'])}**, {r['baseline_label']}")
            lines.append(f"- ratio {r['ratio']:.4g}; target {r['target']}: "
                         + "; ".join(f"{c['quantity']} = {_fmt(c['value'])} -> {_met(c['met'])}"
                                     for c in r["checks"]))
            lines.append(f"- timed: {r['timed']}")
        else:
            lines.append(f"- status: {r['status']}")
        for n in r["notes"]:
            lines.append(f"- {n}")
        lines.append(f"- load average (1 min) before -> after: {_loads(r)}; "
                     f"row took {r.get('seconds', 0):.1f} s")
        lines.append("")
    sc = doc.get("scaling")
    if sc:
        lines += ["## Learner scaling", ""]
        if "error" in sc:
            lines += [f"error: {sc['error']}", ""]
        else:
            bd, bl = sc["by_demos"], sc["by_length"]
            lines += [
                f"{sc['timed']}. Load average (1 min) {sc['loadavg'][0]} -> {sc['loadavg'][1]}.",
                "",
                f"- vs demonstrations ({bd['trusted']} trusted, {bd['partitions']} partitions): "
                f"log-log slope **{bd['slope']:.2f}** (expected ~{bd['expected']:g}; Fréchet "
                f"part alone {_fmt(bd.get('slope_frechet'))}): "
                + ", ".join(f"{p['demos']}: {p['seconds']:.3f} s" for p in bd["points"]),
                f"- vs partition length ({bl['demos']} demos x {bl['trusted']} trusted, one "
                f"partition): log-log slope **{bl['slope']:.2f}** (expected ~{bl['expected']:g}; "
                f"Fréchet part alone {_fmt(bl.get('slope_frechet'))}): "
                + ", ".join(f"{p['length']}: {p['seconds']:.3f} s" for p in bl["points"]),
                "",
            ]
            if with_plot:
                lines += ["![learner scaling](learner_scaling.png)", ""]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- driver


def parse_rows(text: str | Sequence[str] | None) -> list[str]:
    """Row ids from ``"1,3,scaling"`` / names; None -> every row. Unknown names are an error."""
    if text is None:
        return list(ROWS)
    items = text.replace(",", " ").split() if isinstance(text, str) else [str(x) for x in text]
    by_name = {v: k for k, v in ROWS.items()}
    by_name["scal"] = "scaling"
    out: list[str] = []
    for it in items:
        key = it.strip().lower()
        rid = key if key in ROWS else by_name.get(key)
        if rid is None:
            raise ValueError(f"unknown bench row {it!r}; choose from "
                             + ", ".join(f"{k} ({v})" for k, v in ROWS.items()))
        if rid not in out:
            out.append(rid)
    if not out:
        raise ValueError("--only needs at least one row")
    return sorted(out, key=lambda r: (r == "scaling", r))


def check_out(out: Path, overwrite: bool) -> Path:
    """Create ``out`` if needed; refuse existing results unless ``overwrite``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output path {str(out)!r} exists and is not a directory")
    if not overwrite:
        present = [f for f in OUTPUT_FILES if (out / f).exists()]
        if present:
            raise ValueError(f"{str(out)!r} already holds {', '.join(present)}; pass --overwrite "
                             "to replace")
    try:
        out.mkdir(parents=True, exist_ok=True)
        tempfile.NamedTemporaryFile(dir=out, prefix=".bench-probe-").close()
    except OSError as exc:
        raise ValueError(f"output directory {str(out)!r} is not writable: {exc.strerror}") from exc
    return out


def run_bench(rows: str | Sequence[str] | None = None, *, quick: bool = False,
              out: str | Path | None = ".", overwrite: bool = False, full_sweep: bool = False,
              full_memory: bool = False, progress: bool = True, sizes: Sizes | None = None,
              command: str | None = None) -> dict[str, Any]:
    """Run the selected rows and write ``out/{BENCHMARKS.md, benchmarks.json,
    learner_scaling.png}`` (atomically; ``out=None`` writes nothing). Returns the document."""
    from tqdm import tqdm

    from harness.outputs import write_atomic

    ids = parse_rows(rows)
    out_dir = check_out(Path(out), overwrite) if out is not None else None
    sizes = sizes or (Sizes.quick() if quick else Sizes.default())
    t_start = time.perf_counter()
    load_start = [round(x, 2) for x in os.getloadavg()]
    bar = tqdm(total=len(ids), desc="bench", unit="row", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)

    def say(msg: str) -> None:
        bar.set_postfix_str(msg[:70], refresh=True)

    ctx = _Context(sizes, quick, say)
    runners: dict[str, Callable[[], dict[str, Any]]] = {
        "1": lambda: row_frechet(ctx),
        "2": lambda: row_learner_round(ctx),
        "3": lambda: row_policy_eval(ctx),
        "4": lambda: row_generation(ctx),
        "5": lambda: row_tournament_cpus(ctx),
        "6": lambda: row_recording(ctx),
        "7": lambda: row_memory(ctx, full=full_memory),
        "8": lambda: row_sweep(ctx, full=full_sweep),
    }
    results: list[dict[str, Any]] = []
    scaling: dict[str, Any] | None = None
    try:
        for rid in ids:
            bar.set_description(f"bench {rid} {ROWS[rid]}")
            l0, t0 = _load(), time.perf_counter()
            if rid == "scaling":
                try:
                    scaling = run_scaling(ctx)
                except Exception as exc:
                    scaling = {"error": f"{type(exc).__name__}: {exc}"}
                bar.update()
                continue
            if rid == "8" and quick and not full_sweep:
                row = _empty_row(rid, "skipped", "skipped in quick mode: the default mode "
                                 "estimates the paper-scale sweep, --full-sweep runs it")
            else:
                try:
                    row = runners[rid]()
                except Exception as exc:
                    row = _empty_row(rid, "error", f"{type(exc).__name__}: {exc}")
            row["seconds"] = time.perf_counter() - t0
            row["loadavg"] = [l0, _load()]
            results.append(row)
            bar.update()
    finally:
        bar.close()
    doc: dict[str, Any] = {
        "schema": 1,
        "mode": "quick" if quick else "default",
        "command": command or "harness.bench.run_bench(" + ", ".join(
            [f"rows={ids!r}", f"quick={quick}"] + (["full_sweep=True"] if full_sweep else [])) + ")",
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "machine": machine_info(),
        "loadavg_start": load_start,
        "loadavg_end": [round(x, 2) for x in os.getloadavg()],
        "sizes": dataclasses.asdict(sizes),
        "rows": results,
        "wall_seconds": time.perf_counter() - t_start,
    }
    if scaling is not None:
        doc["scaling"] = scaling
    doc = _clean(doc)
    if out_dir is not None:
        with_plot = bool(scaling) and "error" not in scaling
        if with_plot:
            write_atomic(out_dir / "learner_scaling.png", plot_scaling(doc["scaling"]))
        write_atomic(out_dir / "benchmarks.json", json.dumps(doc, indent=2) + "\n")
        write_atomic(out_dir / "BENCHMARKS.md", markdown(doc, with_plot))
    return doc


def _handler(args: argparse.Namespace) -> int:
    command = "lfd-arena bench" + "".join(f" {shlex.quote(a)}" for a in _argv_of(args))
    doc = run_bench(args.only, quick=args.quick, out=args.out, overwrite=args.overwrite,
                    full_sweep=args.full_sweep, full_memory=args.full_memory,
                    progress=not args.quiet, command=command)
    print(console_table(doc["rows"]))
    sc = doc.get("scaling")
    if sc and "error" not in sc:
        print(f"learner scaling (score(); Fréchet part alone): slope vs demonstrations "
              f"{sc['by_demos']['slope']:.2f}; {sc['by_demos']['slope_frechet']:.2f} (expected ~1), "
              f"vs partition length {sc['by_length']['slope']:.2f}; "
              f"{sc['by_length']['slope_frechet']:.2f} (expected ~2)")
    print(f"wrote {Path(args.out) / 'BENCHMARKS.md'} and {Path(args.out) / 'benchmarks.json'} "
          f"({doc['wall_seconds']:.0f} s)")
    return 0


def _display_path(path: str | Path) -> str:
    """``path`` relative to the working directory when inside it (no machine paths in
    the results), else as given."""
    try:
        rel = os.path.relpath(Path(path).resolve(), Path.cwd().resolve())
    except ValueError:
        return str(path)
    return str(path) if rel.startswith("..") else rel


def _argv_of(args: argparse.Namespace) -> list[str]:
    parts = []
    if args.quick:
        parts.append("--quick")
    parts += ["--out", _display_path(args.out)]
    if args.only:
        parts += ["--only", ",".join(args.only)]
    for flag in ("overwrite", "full_sweep", "full_memory"):
        if getattr(args, flag):
            parts.append("--" + flag.replace("_", "-"))
    return parts


def _rows_arg(text: str) -> list[str]:
    try:
        return parse_rows(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``bench`` subcommand to an ``add_subparsers()`` action."""
    p = sub.add_parser(
        "bench", help="measure the performance targets, each against a baseline",
        description=("Measure every performance target as a ratio against a baseline run "
                     "side by side; write DIR/BENCHMARKS.md, DIR/benchmarks.json and "
                     "DIR/learner_scaling.png. Rows: "
                     + ", ".join(f"{k} {v}" for k, v in ROWS.items()) + "."))
    p.add_argument("--quick", action="store_true", help="small sizes for CI (a few minutes)")
    p.add_argument("--out", default=".", metavar="DIR", help="output directory (default: .)")
    p.add_argument("--overwrite", action="store_true", help="replace earlier results in DIR")
    p.add_argument("--only", type=_rows_arg, default=None, metavar="ROW[,ROW]",
                   help="run only these rows (ids or names, e.g. 1,3,scaling)")
    p.add_argument("--full-sweep", action="store_true",
                   help="row 8: run the paper-scale sweep instead of extrapolating (about 30+ min)")
    p.add_argument("--full-memory", action="store_true",
                   help="row 7: run every match of the default tournament (default mode runs 2)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_handler)
    return p
