"""Memory of a run as it goes: the RSS of every process of the driver's process tree, by
role, and the Ray object store's use. For the long-run and memory measurements
(``python -m harness.bench.soak``, ``python -m harness.bench.sweep_memory``) and the soak test.

A local Ray instance started by the driver (GCS, raylet, its workers) is made of
descendants of the driver's process, so the tree holds every process of the run; on a
cluster joined with ``--address`` only this machine's part of it is seen.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any

__all__ = [
    "MemoryMonitor",
    "PeriodicSampler",
    "Sample",
    "object_store_usage",
    "process_tree",
    "tree_processes",
]


def _role(cmdline: list[str], root: bool) -> str:
    """``driver``, a Ray actor's class (``ray::LearnerActor.play`` -> ``LearnerActor``),
    ``ray::IDLE`` (an idle pooled worker), or the executable of another Ray process
    (``raylet``, ``gcs_server``, ...)."""
    if root:
        return "driver"
    if not cmdline:
        return "other"
    head = cmdline[0]
    if head.startswith("ray::"):
        return head[5:].split(".", 1)[0].split(" ", 1)[0] or "ray::?"
    exe = head.rsplit("/", 1)[-1]
    if exe.startswith("python"):
        for arg in cmdline[1:]:
            if arg.endswith(".py"):
                return arg.rsplit("/", 1)[-1][:-3]  # e.g. ray's dashboard agents, log monitor
        return "python"
    return exe


def tree_processes() -> list[Any]:
    """This process and every descendant, as ``psutil.Process`` objects (a descendant that
    vanishes while the tree is walked is left out)."""
    import psutil

    me = psutil.Process()
    procs = [me]
    try:
        procs += me.children(recursive=True)
    except psutil.Error:
        pass
    return procs


def process_tree() -> list[tuple[int, str, int]]:
    """(pid, role, RSS bytes) of this process and every descendant."""
    import psutil

    me = psutil.Process()
    out = []
    for p in tree_processes():
        try:
            rss = p.memory_info().rss
            cmd = p.cmdline()
        except psutil.Error:
            continue
        out.append((p.pid, _role(cmd, p.pid == me.pid), int(rss)))
    return out


def object_store_usage() -> tuple[int, int] | None:
    """(bytes used in the object store of the Ray cluster this process is connected to,
    summed over its nodes; bytes of this process's own in-process store of small objects),
    or None when Ray is not initialised.

    The object store's use is its capacity minus what the raylets report available of
    the ``object_store_memory`` resource (they report it as objects come and go)."""
    try:
        import ray
        import ray._private.worker as ray_worker

        if not ray.is_initialized():
            return None
        total = ray.cluster_resources().get("object_store_memory", 0.0)
        free = ray.available_resources().get("object_store_memory", 0.0)
        worker: Any = ray_worker.global_worker  # its core_worker is set when Ray connects
        local = worker.core_worker.get_local_memory_store_bytes_used()
        return int(total - free), int(local)
    except Exception:
        return None


@dataclasses.dataclass(frozen=True)
class Sample:
    t: float
    """Seconds since the monitor started."""
    progress: int
    """The caller's progress counter (e.g. completed rounds) when the sample was taken."""
    rss: dict[int, tuple[str, int]]
    """pid -> (role, RSS bytes)."""
    store_bytes: int | None
    """Bytes used in the object store (see :func:`object_store_usage`)."""
    local_store_bytes: int | None
    """Bytes of the driver's in-process store of small objects."""

    def total(self, roles: set[str] | None = None) -> int:
        return sum(r for role, r in self.rss.values() if roles is None or role in roles)

    def by_role(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for role, r in self.rss.values():
            out[role] = out.get(role, 0) + r
        return out


class PeriodicSampler:
    """Calls :meth:`sample` every ``interval`` seconds in a daemon thread between
    ``__enter__`` and ``__exit__``; a sample that fails (a process vanished mid-read) is
    skipped. Subclasses define :meth:`sample`, which appends to :attr:`samples`."""

    def __init__(self, interval: float, name: str, join_timeout: float = 30.0) -> None:
        self.interval = interval
        self.samples: list[Any] = []
        self._join_timeout = join_timeout
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._t0 = time.perf_counter()

    def now(self) -> float:
        """Seconds since the sampler was made (the clock of its samples)."""
        return time.perf_counter() - self._t0

    def sample(self) -> Any:  # pragma: no cover - defined by subclasses
        raise NotImplementedError

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.sample()
            except Exception:  # pragma: no cover - a process vanished mid-read
                pass
            self._stop.wait(self.interval)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join(timeout=self._join_timeout)


class MemoryMonitor(PeriodicSampler):
    """Samples :func:`process_tree` (and, with ``store``, :func:`object_store_usage`)
    every ``interval`` seconds in a daemon thread; ``progress`` is a counter the caller
    advances (:meth:`advance`) so that samples can be placed in the run (e.g. by round).
    """

    samples: list[Sample]

    def __init__(self, interval: float = 1.0, store: bool = True) -> None:
        super().__init__(interval, "memory-monitor")
        self.store = store
        self.progress = 0

    def advance(self, n: int = 1) -> None:
        self.progress += n

    def sample(self) -> Sample:
        rss = {pid: (role, r) for pid, role, r in process_tree()}
        used = object_store_usage() if self.store else None
        s = Sample(
            self.now(),
            self.progress,
            rss,
            None if used is None else used[0],
            None if used is None else used[1],
        )
        self.samples.append(s)
        return s

    def peak(self) -> Sample | None:
        """The sample with the largest RSS sum over the tree."""
        return max(self.samples, key=lambda s: s.total(), default=None)
