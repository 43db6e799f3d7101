"""What the rows of one ``lfd-arena bench`` run share: generated trajectories and
tournament runs, each made once."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

from components.experts import HeuristicExpert, generate_trajectories
from harness.bench.pinned import run_local_tournament
from harness.bench.sizes import Sizes

__all__ = ["TRUSTED_SEED_BASE", "Context"]

TRUSTED_SEED_BASE = 500_000
"""Trusted trajectories use reset seeds from here; demonstrations from 0."""


class Context:
    """State shared by the rows of one run: generated trajectories, tournament runs."""

    def __init__(self, sizes: Sizes, progress: Callable[[str], None]) -> None:
        self.sizes = sizes
        self.say = progress
        self._trajs: dict[str, list] = {"demos": [], "trusted": []}
        self.generation: dict[str, dict[str, float]] = {}
        self._tournaments: dict[tuple, dict[str, Any]] = {}
        self._uses: dict[tuple, int] = {}

    def heuristic(self, kind: str, n: int) -> list:
        """The first ``n`` heuristic trajectories of ``kind`` (demos or trusted), generated once."""
        have = self._trajs[kind]
        if len(have) < n:
            base = 0 if kind == "demos" else TRUSTED_SEED_BASE
            id_base = 0 if kind == "demos" else 2_000_000
            lo = len(have)
            self.say(f"generating {n - lo} {kind} trajectories")
            t0 = time.perf_counter()
            new = generate_trajectories(
                HeuristicExpert(), range(base + lo, base + n), ids=range(id_base + lo, id_base + n)
            )
            dt = time.perf_counter() - t0
            g = self.generation.setdefault(kind, {"trajectories": 0, "steps": 0, "seconds": 0.0})
            g["trajectories"] += len(new)
            g["steps"] += sum(len(t) for t in new)
            g["seconds"] += dt
            have.extend(new)
        return have[:n]

    @staticmethod
    def _key(cfg, num_cpus: int, memory: bool, repeat: int) -> tuple:
        return (json.dumps(cfg.to_dict(), sort_keys=True), num_cpus, memory, repeat)

    def was_reused(self, cfg, num_cpus: int, memory: bool = False, repeat: int = 0) -> bool:
        """Whether the last :meth:`tournament` call for this run reused an earlier run."""
        return self._uses.get(self._key(cfg, num_cpus, memory, repeat), 0) > 1

    def tournament(
        self, cfg, num_cpus: int, memory: bool = False, repeat: int = 0
    ) -> dict[str, Any]:
        """One tournament run per (config, CPUs, memory sampled or not, repeat) and bench
        run, shared by the rows. The rows that time a run take it unsampled (the sampler's
        reads of every process's memory map take CPU from the run); row 7 takes a sampled
        one. ``repeat`` > 0: another run of the same configuration (row 6's pairs)."""
        key = self._key(cfg, num_cpus, memory, repeat)
        self._uses[key] = self._uses.get(key, 0) + 1
        if key not in self._tournaments:
            self.say(
                f"tournament on {num_cpus} CPU(s), record={cfg.record}"
                + (", memory sampled" if memory else "")
            )
            self._tournaments[key] = run_local_tournament(
                cfg, num_cpus, idle_seconds=self.sizes.idle_seconds, memory=memory
            )
        return self._tournaments[key]
