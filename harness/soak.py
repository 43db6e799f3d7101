"""A long tournament with its memory sampled as it runs (``python -m harness.bench.soak``, the
slow test ``tests/reliability/test_soak.py``).

The soak plays many short matches on a local Ray instance: every slot's expert and learner
actors, the evaluators and the recorder serve match after match, so anything a match
leaves behind shows as growth. The RSS of the driver and of every process of its tree
(the actors by class) and the object store's use are sampled every second with the
number of completed rounds; growth compares the last fifth of the rounds with the
fifth after the warm-up (the first fifth: imports, first allocations, caches of the seeds):
the peaks of the RSS, the means of the object stores (which hold only what is in flight).
"""

from __future__ import annotations

import dataclasses
import logging
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = [
    "ACTORS",
    "NOISE",
    "STORES",
    "SoakReport",
    "run_soak",
    "sample_quantities",
    "soak_config",
]

ACTORS = ("ExpertActor", "LearnerActor", "EvaluatorActor", "Recorder")
"""The actor classes whose processes are followed (by the title Ray gives them)."""


def soak_config(rounds: int = 6, seeds: int = 3, **overrides: Any):
    """The fast tournament with more strategies: 6 expert strategies x 5 learner strategies
    x ``seeds`` seeds plus a reference per seed, ``rounds`` rounds each (6 x 3 seeds:
    93 matches, 558 rounds)."""
    from harness.tournament.config import TournamentConfig

    base: dict[str, Any] = dict(
        expert_strategies=("fixed", "paper", "random", "exp3", "regret", "best"),
        learner_strategies=("accept-all", "fixed", "paper", "hedge", "regret"),
        seeds=tuple(range(seeds)),
        rounds=rounds,
        replay=False,
    )
    base.update(overrides)
    return TournamentConfig.fast(**base)


STORES = ("object store used", "driver's in-process object store")
"""Quantities that hold only what is in flight (a few hundred KiB that come and go): their
windows are compared by their means, with :data:`NOISE` as the floor of the growth."""
NOISE = 0.5 * (1 << 20)


@dataclasses.dataclass
class SoakReport:
    rounds: int
    matches: int
    wall_seconds: float
    samples: list[Any]
    """The :class:`~harness.distributed.monitor.Sample` s, in order."""
    series: dict[str, list[tuple[int, float]]]
    """Per quantity: (completed rounds, bytes) of every sample."""
    window: dict[str, tuple[float, float]]
    """Per quantity: (peak in the window after the warm-up, peak in the last window)."""
    means: dict[str, tuple[float, float]]
    """Per quantity: the means of the same windows."""

    def growth(self, name: str) -> float:
        """Relative growth between the windows: of the peaks (RSS), of the means (stores)."""
        warm, last = (self.means if name in STORES else self.window)[name]
        return last / warm - 1 if warm > 0 else float("inf") if last > 0 else 0.0

    def grown(self, name: str, limit: float) -> bool:
        """Whether ``name`` grew by more than ``limit`` (for the stores: and by more than
        :data:`NOISE` bytes)."""
        warm, last = (self.means if name in STORES else self.window)[name]
        if name in STORES and last - warm <= NOISE:
            return False
        return last > (1 + limit) * warm

    def table(self) -> str:
        rows = [
            "| quantity | after warm-up: peak (mean) | at the end: peak (mean) | growth |",
            "|---|---|---|---|",
        ]
        for name, (warm, last) in self.window.items():
            mw, ml = self.means[name]
            unit, div = ("KiB", 1 << 10) if name in STORES else ("MiB", 1 << 20)
            how = " of the means" if name in STORES else " of the peaks"
            rows.append(
                f"| {name} | {warm / div:.1f} ({mw / div:.1f}) {unit} | {last / div:.1f} "
                f"({ml / div:.1f}) {unit} | {self.growth(name):+.1%}{how} |"
            )
        return "\n".join(rows)


def sample_quantities(sample) -> dict[str, float]:
    """One :class:`~harness.distributed.monitor.Sample` as the quantities the soak follows
    (bytes), by name."""
    by = sample.by_role()
    q = {"driver RSS": by.get("driver", 0), "actors RSS (sum)": sum(by.get(a, 0) for a in ACTORS)}
    for a in ACTORS:
        q[f"{a} RSS (sum)"] = by.get(a, 0)
    q["process tree RSS (sum)"] = sample.total()
    if sample.store_bytes is not None:
        q["object store used"] = sample.store_bytes
        q["driver's in-process object store"] = sample.local_store_bytes
    return q


def run_soak(
    cfg,
    *,
    num_cpus: int = 2,
    interval: float = 1.0,
    out_dir: Path | None = None,
    warmup: float = 0.2,
) -> SoakReport:
    """``run_tournament(cfg)`` on a fresh local Ray instance of ``num_cpus`` CPUs (127.0.0.1
    only) with a :class:`~harness.distributed.monitor.MemoryMonitor`; the windows are the rounds
    ``[warmup, 2 warmup)`` and ``[1 - warmup, 1)`` of the total."""
    import ray

    from harness.distributed.monitor import MemoryMonitor
    from harness.tournament.run import run_tournament

    if ray.is_initialized():
        raise RuntimeError("the soak starts its own local Ray instance")
    ray.init(
        num_cpus=num_cpus,
        address="local",
        _node_ip_address="127.0.0.1",
        include_dashboard=False,
        log_to_driver=False,
        logging_level=logging.WARNING,
    )
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="lfd-soak-") as tmp:
            out = Path(out_dir) if out_dir is not None else Path(tmp)
            with MemoryMonitor(interval, store=True) as mon:
                res = run_tournament(
                    cfg, progress=False, out_dir=out, on_round=lambda match, rnd: mon.advance()
                )
    finally:
        ray.shutdown()
    wall = time.perf_counter() - t0
    total = len(res.matches) * cfg.rounds
    series: dict[str, list[tuple[int, float]]] = {}
    for s in mon.samples:
        for name, v in sample_quantities(s).items():
            series.setdefault(name, []).append((s.progress, float(v)))
    lo, hi, end = warmup * total, 2 * warmup * total, (1 - warmup) * total
    window, means = {}, {}
    for name, pts in series.items():
        warm = [v for r, v in pts if lo <= r < hi]
        # the last rounds (not the report written after them: its imports are no leak)
        last = [v for r, v in pts if end <= r < total]
        if warm and last:
            window[name] = (max(warm), max(last))
            means[name] = (sum(warm) / len(warm), sum(last) / len(last))
    return SoakReport(total, len(res.matches), wall, mon.samples, series, window, means)
