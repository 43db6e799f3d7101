"""The memory samplers of the soak run and of the bench share one sampling thread."""

from __future__ import annotations

import os
import time

from harness.bench.memory import MemorySampler, tree_memory
from harness.distributed.monitor import MemoryMonitor, PeriodicSampler, process_tree


class _Flaky(PeriodicSampler):
    """Fails on its second sample: the thread must skip it and go on."""

    def __init__(self) -> None:
        super().__init__(0.01, "flaky")
        self.calls = 0

    def sample(self):
        self.calls += 1
        if self.calls == 2:
            raise RuntimeError("a process vanished")
        self.samples.append(self.calls)
        return self.calls


def _until(cond, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)


def test_a_failed_sample_is_skipped_and_sampling_stops_on_exit():
    with _Flaky() as s:
        _until(lambda: s.calls >= 4)
    n = s.calls
    assert 2 not in s.samples and {1, 3, 4} <= set(s.samples)
    time.sleep(0.05)
    assert s.calls == n  # the thread ended with the block


def test_memory_monitor_samples_this_process_with_the_callers_progress():
    with MemoryMonitor(0.01, store=False) as mon:
        _until(lambda: len(mon.samples) >= 1)
        mon.advance(3)
        _until(lambda: mon.samples[-1].progress == 3)
    first, last = mon.samples[0], mon.samples[-1]
    assert first.progress == 0 and last.progress == 3
    assert first.rss[os.getpid()][0] == "driver" and first.rss[os.getpid()][1] > 0
    assert mon.peak() is max(mon.samples, key=lambda s: s.total())
    assert last.t >= first.t and first.store_bytes is None
    assert {pid for pid, _, _ in process_tree()} >= {os.getpid()}


def test_memory_sampler_peak_is_the_largest_rss_sum_after_since():
    with MemorySampler(0.01) as m:
        _until(lambda: len(m.samples) >= 3)
    rss, n, pss = m.peak()
    assert rss == max(r for _, r, _, _ in m.samples) and n >= 1
    assert pss == max(p for _, _, p, _ in m.samples)
    later = m.samples[-1][0]
    assert m.peak(since=later)[0] == m.samples[-1][1]
    assert m.peak(since=later + 1e9) == (0, 0, 0)
    assert tree_memory()[2] >= 1
