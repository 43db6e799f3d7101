"""Memory of the bench's process tree (the driver and the Ray processes it started),
sampled in a thread."""

from __future__ import annotations

import threading
import time
from typing import Any

__all__ = ["MemorySampler", "tree_memory"]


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
