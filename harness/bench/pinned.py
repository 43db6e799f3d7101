"""A tournament on a fresh local Ray instance confined to N cores, its memory sampled or
not: what rows 5-7 and 10 of ``lfd-arena bench`` measure."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import ray

from harness.bench.measure import loadavg_1min
from harness.bench.memory import MemorySampler
from harness.tournament.run import run_tournament

__all__ = ["init_local", "pinned_cores", "run_local_tournament"]


def pinned_cores(num_cpus: int) -> set[int] | None:
    """The first ``num_cpus`` cores this process may run on (None when they cannot be
    pinned: no ``sched_setaffinity`` or fewer cores)."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    return set(cores[:num_cpus]) if len(cores) >= num_cpus else None


def init_local(num_cpus: int) -> None:
    """A fresh, quiet local Ray instance of ``num_cpus`` CPUs on 127.0.0.1."""
    ray.init(
        address="local",
        num_cpus=num_cpus,
        include_dashboard=False,
        log_to_driver=False,
        _node_ip_address="127.0.0.1",
        configure_logging=True,
        logging_level=logging.WARNING,
    )


def run_local_tournament(
    cfg, num_cpus: int, *, idle_seconds: float = 2.0, memory: bool = True
) -> dict[str, Any]:
    """``run_tournament`` on a fresh local Ray instance of ``num_cpus`` CPUs; ``ray.init`` /
    ``shutdown`` around. With ``memory`` the RSS and PSS of the driver and every Ray process
    are sampled every 0.5 s in a thread (the idle instance for ``idle_seconds`` first).
    Sampling reads every process's memory map, which costs CPU beside the run, so a run
    timed for its throughput is made without it (its memory fields are None).

    The instance is also confined to ``num_cpus`` physical cores (CPU affinity, inherited
    by every Ray process): Ray's CPU count is a scheduling label, and actors that take 0
    CPUs (experts, evaluators) would otherwise run on the other cores too."""
    if ray.is_initialized():
        raise RuntimeError(
            "Ray is already initialised in this process; the tournament rows "
            "start their own local instances"
        )
    cfg = dataclasses.replace(cfg, num_cpus=num_cpus, address="")
    pinned = pinned_cores(num_cpus)
    saved = os.sched_getaffinity(0) if pinned is not None else None
    try:
        if pinned is not None:
            os.sched_setaffinity(0, pinned)
        return _run_local_tournament(cfg, num_cpus, idle_seconds, pinned, memory)
    finally:
        if saved is not None:
            os.sched_setaffinity(0, saved)


def _run_local_tournament(
    cfg, num_cpus: int, idle_seconds: float, pinned, memory: bool
) -> dict[str, Any]:
    t0 = time.perf_counter()
    mem = MemorySampler(0.5) if memory else None
    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="lfd-bench-"))
        if mem is not None:
            stack.enter_context(mem)
        init_local(num_cpus)
        try:
            t_init = time.perf_counter() - t0
            idle: list[int] = []
            run_from = 0.0
            if mem is not None:
                idle_from = mem.now()
                time.sleep(idle_seconds)
                idle = [r for t, r, _, _ in mem.samples if t >= idle_from]
                run_from = mem.now()
            load0 = loadavg_1min()
            res = run_tournament(cfg, progress=False, out_dir=Path(tmp))
            load1 = loadavg_1min()
            mcap = Path(tmp) / "tournament.mcap"
            mcap_bytes = mcap.stat().st_size if mcap.exists() else 0
        finally:
            ray.shutdown()
    run = res.run
    assert run is not None, "a run just played has its facts"
    out: dict[str, Any] = {
        "config": cfg.to_dict(),
        "num_cpus": num_cpus,
        "cluster_cpus": run.cluster_cpus,
        "matches": len(res.matches),
        "rounds": len(res.matches) * cfg.rounds,
        "wall_seconds": float(run.wall_seconds),
        "rounds_per_minute": float(run.rounds_per_minute),
        "ray_init_seconds": t_init,
        "total_seconds": time.perf_counter() - t0,
        "memory_sampled": mem is not None,
        "idle_rss_bytes": None,
        "peak_rss_bytes": None,
        "peak_pss_bytes": None,
        "processes_at_peak": None,
        "samples": 0,
        "recorded_messages": int(run.recorded_messages),
        "mcap_bytes": int(mcap_bytes),
        "loadavg": [load0, load1],
        "cores": sorted(pinned) if pinned is not None else None,
    }
    if mem is not None:
        peak, nproc, peak_pss = mem.peak(run_from)
        out.update(
            idle_rss_bytes=int(np.median(idle)) if idle else 0,
            peak_rss_bytes=int(peak),
            peak_pss_bytes=int(peak_pss),
            processes_at_peak=int(nproc),
            samples=len(mem.samples),
        )
    return out
