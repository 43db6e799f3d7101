"""Flush policy: what a killed process leaves on disk; finish() on errors and signals."""

from __future__ import annotations

import os
import shutil
import signal
import time

import numpy as np
import pytest

from recordings import RecordingWriter, open_recording, recover
from tests.recordings.factories import make_traj


def _snapshot_and_recover(path, tmp_path, name: str) -> int:
    """Copy the file as a killed process would leave it, recover the copy, count messages."""
    copy = tmp_path / f"{name}.mcap"
    shutil.copy(path, copy)
    report = recover(copy, tmp_path / f"{name}.fixed.mcap")
    return report.messages_kept


def test_flush_every_n_messages(tmp_path):
    rng = np.random.default_rng(1)
    path = tmp_path / "run.mcap"
    w = RecordingWriter(path, flush_every_messages=5, flush_every_seconds=None)
    trajs = [make_traj(rng, i) for i in range(12)]
    for i, t in enumerate(trajs[:4]):
        w.write_demo(t, round=i)
    assert _snapshot_and_recover(path, tmp_path, "s4") == 0  # still in the open chunk
    w.write_demo(trajs[4])
    assert _snapshot_and_recover(path, tmp_path, "s5") == 5
    for t in trajs[5:12]:
        w.write_demo(t)
    assert _snapshot_and_recover(path, tmp_path, "s12") == 10
    with open_recording(tmp_path / "s12.fixed.mcap") as rec:
        assert list(rec.demos()) == trajs[:10]
    w.finish()
    with open_recording(path) as rec:
        assert list(rec.demos()) == trajs


def test_flush_every_t_seconds(tmp_path):
    rng = np.random.default_rng(2)
    path = tmp_path / "run.mcap"
    w = RecordingWriter(path, flush_every_messages=None, flush_every_seconds=0.2)
    w.write_demo(make_traj(rng, 0))
    assert _snapshot_and_recover(path, tmp_path, "a") == 0
    time.sleep(0.25)
    w.write_demo(make_traj(rng, 1))  # the first write after the period flushes both
    assert _snapshot_and_recover(path, tmp_path, "b") == 2
    w.write_demo(make_traj(rng, 2))
    assert _snapshot_and_recover(path, tmp_path, "c") == 2
    w.flush()  # explicit flush
    assert _snapshot_and_recover(path, tmp_path, "d") == 3
    w.finish()


def test_no_flush_policy_keeps_chunk_in_memory_up_to_chunk_size(tmp_path):
    rng = np.random.default_rng(3)
    path = tmp_path / "run.mcap"
    w = RecordingWriter(path, flush_every_messages=None, flush_every_seconds=None, chunk_size=8000)
    for i in range(20):
        w.write_demo(make_traj(rng, i, steps=50))  # ~2 KB each: a chunk closes every ~4
    kept = _snapshot_and_recover(path, tmp_path, "x")
    assert 10 <= kept < 20
    w.finish()


def test_metadata_is_on_disk_at_once(tmp_path):
    path = tmp_path / "run.mcap"
    w = RecordingWriter(path, config={"a": 1})
    copy = tmp_path / "copy.mcap"
    shutil.copy(path, copy)
    recover(copy, tmp_path / "fixed.mcap")
    with open_recording(tmp_path / "fixed.mcap") as rec:
        assert rec.run_config() == {"a": 1}
    w.finish()


def test_context_manager_finishes_on_exception(tmp_path):
    rng = np.random.default_rng(4)
    path = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt), RecordingWriter(path, flush_every_messages=None) as w:
        w.write_demo(make_traj(rng, 0))
        raise KeyboardInterrupt
    assert w.finished
    with open_recording(path) as rec:
        assert len(list(rec.demos())) == 1


def test_signal_during_write_is_deferred(tmp_path):
    """SIGINT/SIGTERM are raised between writes, so the file is finished and valid."""
    rng = np.random.default_rng(5)
    path = tmp_path / "run.mcap"
    trajs = [make_traj(rng, i) for i in range(3)]
    with pytest.raises(SystemExit) as info, RecordingWriter(path) as w:
        w.install_signal_handlers()
        w.write_demo(trajs[0])
        # a signal arriving while a write is in progress only marks it ...
        w._busy = True
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        w._busy = False
        assert w._deferred_signal == signal.SIGTERM
        w.write_demo(trajs[1])  # ... and is raised once that write is complete
        pytest.fail("SIGTERM was not raised")  # pragma: no cover
    assert info.value.code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is not w._on_signal  # handlers restored
    with open_recording(path) as rec:
        assert list(rec.demos()) == trajs[:2]


def test_sigint_between_writes_raises_keyboard_interrupt(tmp_path):
    path = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt), RecordingWriter(path) as w:
        w.install_signal_handlers([signal.SIGINT])
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.5)
        pytest.fail("SIGINT was not raised")  # pragma: no cover
    with open_recording(path) as rec:
        assert rec.summary().total_messages == 0


def test_bad_policy_values(tmp_path):
    from recordings import RecordingError

    with pytest.raises(RecordingError):
        RecordingWriter(tmp_path / "a.mcap", flush_every_messages=-1)
    with pytest.raises(RecordingError):
        RecordingWriter(tmp_path / "b.mcap", chunk_size=0)
    with pytest.raises(RecordingError, match="cannot create"):
        RecordingWriter(tmp_path / "no" / "such" / "dir.mcap")


def test_concurrent_use_is_refused(tmp_path):
    rng = np.random.default_rng(6)
    with RecordingWriter(tmp_path / "run.mcap") as w:
        assert w._lock.acquire(blocking=False)  # as if another thread were inside a write
        try:
            with pytest.raises(RuntimeError, match="not thread-safe"):
                w.write_demo(make_traj(rng, 0))
        finally:
            w._lock.release()
        w.write_demo(make_traj(rng, 1))
    with open_recording(tmp_path / "run.mcap") as rec:
        assert [t.id for t in rec.demos()] == [1]
