"""The disk fills up while a run's recording is written, for the tournament and the sweep:
the run ends with one line ``lfd-arena: error: ...`` and exit code 1, the recording keeps
every completed round (``lfd-arena recover`` reads them), no other output is half-written
(results.json, report.md and the plots are written whole or not at all), and once space
is free ``--resume`` finishes the run with the results and recorded records of an
uninterrupted run.

Two ways to fill the disk: a real tmpfs of a few hundred KiB mounted by the test (needs
the right to mount: skipped otherwise), and a file wrapper at the recording writer's file
layer that writes what fits and then fails with ENOSPC (always runs)."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from harness.cli import main
from recordings import RecordingWriteError, RecordingWriter, open_recording, recover
from tests.reliability.diskfull import (
    FullDisk,
    install_full_disk,
    recorder_on_full_disk,
    resize,
    tmpfs,
    uninstall_full_disk,
)
from tests.reliability.faults import FAST_ARGV, assert_same_run, recorded

TOURNAMENT = [*FAST_ARGV, "--max-recording-mb", "100", "-q"]
"""The reliability suite's fast config (tests/reliability/faults.py) through the CLI. The
bound on the recording replaces the check of the free space before the run (harness.limits),
which would refuse a disk too small for the recording before it fills up: this suite is
about the disk filling up while the recording is written."""
TOURNAMENT_ROUNDS = 15
SWEEP = [
    "sweep",
    "--fast",
    "--sigmas",
    "0,0.27,0.54,0.81",
    "--n-trajectories",
    "12",
    "--n-eval",
    "3",
    "--max-recording-mb",
    "100",
    "-q",
]
"""A fast sweep through the CLI, its recording bound set for the same reason as the
tournament's (harness.sweep.limits checks the free space too)."""
SWEEP_POINTS = 4


def _page(n: int) -> int:
    return max(4, -(-int(n) // 4096) * 4)  # KiB, whole 4 KiB pages


def _only_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert "Traceback" not in err, err
    ours = [ln for ln in lines if ln.startswith("lfd-arena:")]
    assert len(ours) == 1 and lines[-1] == ours[0], err
    return ours[0]


def _check_stopped(code: int, err: str, run: Path, command: str) -> None:
    """Exit code 1, one line naming the full disk and the way on, no complete-looking output."""
    assert code == 1, err
    line = _only_line(err)
    assert line.startswith("lfd-arena: error:") and "No space left on device" in line, line
    assert f"lfd-arena {command} --resume {run}" in line, line
    marker = "results.json" if command == "tournament" else "sweep.json"
    names = sorted(p.name for p in run.iterdir())
    assert marker not in names, names
    # nothing half-written: no temporary files, no lock left behind
    assert not [n for n in names if n.startswith(".")], names


def _recovered(path: Path, tmp_path: Path) -> tuple[int, int]:
    """(completed rounds, end events) that ``lfd-arena recover`` keeps of ``path``."""
    fixed = tmp_path / f"fixed-{path.parent.name}.mcap"
    assert main(["recover", str(path), "-o", str(fixed), "--overwrite"]) == 0
    with open_recording(fixed) as rec:
        rounds = len(list(rec.rounds()))
        ends = sum(1 for e in rec.match_events() if e.event == "end")
    fixed.unlink()
    return rounds, ends


# --------------------------------------------------------------------------- the writer


def test_writer_stops_cleanly_on_a_full_disk(tmp_path, heuristic_pool, monkeypatch):
    """At the file layer: the write that does not fit raises one ENOSPC error naming the
    file, the writer writes nothing more (later calls raise the same error, finish() is a
    no-op), and recovery keeps exactly the demonstrations flushed before."""
    pool = heuristic_pool[:30]

    def write(path, flush_every=5):
        w = RecordingWriter(path, flush_every_messages=None, flush_every_seconds=None)
        flushed = 0
        for i, t in enumerate(pool):
            w.write_demo(t, match="m", round=i)
            if (i + 1) % flush_every == 0:
                w.flush()
                flushed = i + 1
        w.finish()
        return flushed

    write(tmp_path / "whole.mcap")
    room = (tmp_path / "whole.mcap").stat().st_size // 2
    monkeypatch.setattr(
        "recordings.writer.open", lambda p, mode="r": FullDisk(open(p, mode), room), raising=False
    )
    path = tmp_path / "full.mcap"
    w = RecordingWriter(path, flush_every_messages=None, flush_every_seconds=None)
    flushed = 0
    with pytest.raises(RecordingWriteError) as info:
        for i, t in enumerate(pool):
            w.write_demo(t, match="m", round=i)
            if (i + 1) % 5 == 0:
                w.flush()
                flushed = i + 1
    err = info.value
    assert err.errno == errno.ENOSPC and isinstance(err, OSError)
    assert str(err) == f"{path}: cannot write: No space left on device"
    assert w.failed is err and w.finished
    assert 0 < flushed < len(pool)
    size = path.stat().st_size
    assert size == room  # everything that fitted, nothing after
    with pytest.raises(RecordingWriteError, match="No space left on device"):
        w.write_demo(pool[0])
    with pytest.raises(RecordingWriteError):
        w.flush()
    w.finish()
    assert path.stat().st_size == size
    monkeypatch.undo()
    report = recover(path, tmp_path / "fixed.mcap")
    assert not report.complete
    with open_recording(tmp_path / "fixed.mcap") as rec:
        got = list(rec.demos())
    assert len(got) == flushed
    for a, b in zip(got, pool[:flushed], strict=True):
        assert a.id == b.id and np.array_equal(a.acts, b.acts)


def test_recover_to_a_full_disk_writes_nothing(tmp_path, heuristic_pool, capsys):
    """``lfd-arena recover`` onto a disk without room: one line, exit code 1, no output file."""
    src = tmp_path / "run.mcap"
    with RecordingWriter(src) as w:
        for t in heuristic_pool[:10]:
            w.write_demo(t)
    with tmpfs(tmp_path / "disk", 4) as disk:
        code = main(["recover", str(src), "-o", str(disk / "fixed.mcap")])
        err = capsys.readouterr().err
        assert code == 1, err
        assert "No space left on device" in _only_line(err)
        assert list(disk.iterdir()) == []


# --------------------------------------------------------------------------- tournament


def _tournament_resumes(run: Path, baseline, capsys) -> None:
    assert main(["tournament", "--resume", str(run), "-q"]) == 0
    capsys.readouterr()
    res = json.loads((run / "results.json").read_text())
    assert 0 < res["resumed_rounds"] < TOURNAMENT_ROUNDS
    assert_same_run(res, run / "tournament.mcap", baseline["results"], baseline["recorded"])
    assert not (run / "tournament.interrupted.mcap").exists()


def test_tournament_recorder_on_a_full_disk(baseline, tmp_path, monkeypatch, capsys):
    """ENOSPC injected at the file layer of the recorder actor's writer, half-way through
    the recording of the reference run."""
    import harness.tournament.driver

    room = (baseline["dir"] / "tournament.mcap").stat().st_size // 2
    monkeypatch.setattr(harness.tournament.driver, "RecorderActor", recorder_on_full_disk(room))
    code = main([*TOURNAMENT, "--out", str(tmp_path), "--run-id", "run"])
    run = tmp_path / "run"
    _check_stopped(code, capsys.readouterr().err, run, "tournament")
    assert (run / "tournament.mcap").stat().st_size == room
    rounds, _ = _recovered(run / "tournament.mcap", tmp_path)
    assert 0 < rounds < TOURNAMENT_ROUNDS
    monkeypatch.undo()  # space is free again
    _tournament_resumes(run, baseline, capsys)


def test_tournament_on_a_full_tmpfs(baseline, tmp_path, capsys):
    """A real file system that fills up: a tmpfs of half the reference recording's size."""
    size = (baseline["dir"] / "tournament.mcap").stat().st_size
    with tmpfs(tmp_path / "disk", _page(size // 2)) as disk:
        code = main([*TOURNAMENT, "--out", str(disk), "--run-id", "run"])
        run = disk / "run"
        _check_stopped(code, capsys.readouterr().err, run, "tournament")
        rounds, _ = _recovered(run / "tournament.mcap", tmp_path)
        assert 0 < rounds < TOURNAMENT_ROUNDS
        # resuming on the still full disk: one line, and the interrupted run is unchanged
        before = (run / "tournament.mcap").read_bytes()
        code = main(["tournament", "--resume", str(run), "-q"])
        err = capsys.readouterr().err
        assert code == 1 and "No space left on device" in _only_line(err), err
        assert (run / "tournament.mcap").read_bytes() == before
        resize(disk, _page(8 * size))  # space is freed
        _tournament_resumes(run, baseline, capsys)


# --------------------------------------------------------------------------- sweep


@pytest.fixture(scope="module")
def sweep_baseline(ray_session, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep-baseline") / "sweep"
    assert main([*SWEEP, "--out", str(out)]) == 0
    doc = json.loads((out / "sweep.json").read_text())
    ends = _point_ends(out / "sweep.mcap")
    assert len(ends) == SWEEP_POINTS
    half = SWEEP_POINTS // 2
    return {
        "doc": doc,
        "recorded": recorded(out / "sweep.mcap"),
        "size": (out / "sweep.mcap").stat().st_size,
        # room for the first half of the points and part of the next: the disk fills there
        "room": (ends[half - 1] + ends[half]) // 2,
    }


def _point_ends(path: Path) -> list[int]:
    """Per point, in order, the file offset at which the chunk holding its end event (and
    that chunk's message index) ends: a file cut there holds the point."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    with open_recording(path) as rec:
        times = [e.log_time for e in rec.entries("/matches") if e.record.event == "end"]
    return [
        max(
            c.chunk_start_offset + c.chunk_length + c.message_index_length
            for c in summary.chunk_indexes
            if c.message_start_time <= t <= c.message_end_time
        )
        for t in times
    ]


def _without_seconds(points):
    return [json.dumps({k: v for k, v in p.items() if k != "seconds"}) for p in points]


def _sweep_resumes(out: Path, base, capsys) -> None:
    assert main(["sweep", "--resume", str(out), "-q"]) == 0
    capsys.readouterr()
    doc = json.loads((out / "sweep.json").read_text())
    assert 0 < doc["resumed_points"] < SWEEP_POINTS
    assert _without_seconds(doc["points"]) == _without_seconds(base["doc"]["points"])
    assert doc["detection"] == base["doc"]["detection"]
    got = recorded(out / "sweep.mcap")
    for key, want in base["recorded"].items():
        assert got[key] == want, key
    assert not (out / "sweep.interrupted.mcap").exists()
    assert (out / "report.md").read_text().startswith("# lfd-arena sweep")


def test_sweep_recording_on_a_full_disk(sweep_baseline, tmp_path, capsys):
    """ENOSPC injected at the file layer of the sweep's writer (in the driver)."""
    room = sweep_baseline["room"]
    out = tmp_path / "sweep"
    install_full_disk(room, "sweep.mcap")
    try:
        code = main([*SWEEP, "--out", str(out)])
    finally:
        uninstall_full_disk()
    _check_stopped(code, capsys.readouterr().err, out, "sweep")
    _, points = _recovered(out / "sweep.mcap", tmp_path)
    assert 0 < points < SWEEP_POINTS
    # a new sweep does not overwrite the interrupted one; --resume takes no other option
    assert main([*SWEEP, "--out", str(out)]) == 2
    assert "--resume" in _only_line(capsys.readouterr().err)
    assert main(["sweep", "--resume", str(out), "--sigmas", "0.5", "-q"]) == 2
    assert "does not combine with --sigmas" in _only_line(capsys.readouterr().err)
    _sweep_resumes(out, sweep_baseline, capsys)
    # a completed sweep, or a directory that is not there, cannot be resumed
    assert main(["sweep", "--resume", str(out), "-q"]) == 2
    assert "completed sweep" in _only_line(capsys.readouterr().err)
    assert main(["sweep", "--resume", str(tmp_path / "nope"), "-q"]) == 2
    assert "not a sweep directory" in _only_line(capsys.readouterr().err)


def test_sweep_on_a_full_tmpfs(sweep_baseline, tmp_path, capsys):
    with tmpfs(tmp_path / "disk", _page(sweep_baseline["room"])) as disk:
        out = disk / "sweep"
        code = main([*SWEEP, "--out", str(out)])
        _check_stopped(code, capsys.readouterr().err, out, "sweep")
        _, points = _recovered(out / "sweep.mcap", tmp_path)
        assert 0 < points < SWEEP_POINTS
        resize(disk, _page(8 * sweep_baseline["size"]))
        _sweep_resumes(out, sweep_baseline, capsys)
