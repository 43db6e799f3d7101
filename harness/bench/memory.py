"""Memory of the bench's process tree (the driver and the Ray processes it started),
sampled in a thread."""

from __future__ import annotations

from harness.distributed.monitor import PeriodicSampler, tree_processes

__all__ = ["MemorySampler", "tree_memory"]


def tree_memory() -> tuple[int, int, int]:
    """(sum of RSS, sum of PSS, number of processes) of this process and its descendants.

    A local Ray instance started by this process (GCS, raylet, its workers, agents) is
    made of descendants of this process. RSS counts shared pages (shared libraries, the
    object store's mmap) once per process, so its sum is an upper bound; PSS splits each
    shared page between the processes mapping it (0 where the kernel does not report it)."""
    import psutil

    rss = pss = n = 0
    for p in tree_processes():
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


class MemorySampler(PeriodicSampler):
    """Samples :func:`tree_memory` every ``interval`` seconds in a daemon thread: samples
    (seconds, RSS sum, PSS sum, processes)."""

    samples: list[tuple[float, int, int, int]]

    def __init__(self, interval: float = 0.5) -> None:
        super().__init__(interval, "bench-memory", join_timeout=5.0)

    def sample(self) -> tuple[float, int, int, int]:
        rss, pss, n = tree_memory()
        s = (self.now(), rss, pss, n)
        self.samples.append(s)
        return s

    def peak(self, since: float = 0.0) -> tuple[int, int, int]:
        """(peak RSS sum, processes at that sample, peak PSS sum) after ``since``."""
        pts = [(r, n) for t, r, _, n in self.samples if t >= since]
        if not pts:
            return 0, 0, 0
        rss, n = max(pts)
        return rss, n, max(p for t, _, p, _ in self.samples if t >= since)
