"""Recordings of format version 1 still read, audit, replay, recover and upgrade: the file
``data/v1-sample.mcap`` that the version-1 writer wrote, and the files
:func:`tests.recordings.v1.write_version_1` makes like it."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader

from harness.cli import main
from recordings import open_recording
from recordings.schema import message_class
from tests.recordings.factories import write_sample_run
from tests.recordings.v1 import V1_SAMPLE, v1_schemas, write_version_1

SAMPLE_ARGS = {"matches": ("m0", "m1", "m2"), "rounds": 3, "demos": 6}
"""What ``data/v1-sample.mcap`` was written with (tests/recordings/v1.py)."""


def _messages(path):
    with open(path, "rb") as f:
        return [
            (c.topic, s.name, m.data)
            for s, c, m in make_reader(f).iter_messages(log_time_order=False)
        ]


def _same_records(a, b) -> None:
    assert type(a) is type(b)
    for field, x in vars(a).items():
        y = getattr(b, field)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), field
        elif isinstance(x, float) and np.isnan(x):
            assert np.isnan(y), field
        else:
            assert x == y, field


def test_the_version_1_sample_reads_as_what_was_written(tmp_path):
    today = write_sample_run(tmp_path / "today.mcap", **SAMPLE_ARGS)  # the same records
    with open_recording(V1_SAMPLE) as rec:
        assert rec.format_version == "1"
        entries = list(rec.entries())
    assert len(entries) == len(today.written)
    for entry, (topic, record, _) in zip(entries, today.written, strict=True):
        assert entry.topic == topic
        _same_records(entry.record, record)


def test_write_version_1_writes_what_the_version_1_writer_wrote(tmp_path):
    today = write_sample_run(tmp_path / "today.mcap", **SAMPLE_ARGS)
    made = tmp_path / "v1.mcap"
    write_version_1(today.path, made)
    traj = message_class("Trajectory")
    with open(today.path, "rb") as f:  # today's file holds references
        demos = make_reader(f).iter_messages(topics=["/demos"])
        assert all(traj.FromString(m.data).ref for _, _, m in demos)
    assert _messages(made) == _messages(V1_SAMPLE)  # byte for byte, message by message
    with open(made, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert {s.name: s.data for s in summary.schemas.values()} == v1_schemas()
    assert {c.metadata["schema_version"] for c in summary.channels.values()} == {"1"}


def test_a_version_1_recording_audits_replays_and_recovers(tmp_path, capsys):
    for argv in (
        ["audit", str(V1_SAMPLE)],
        ["audit", str(V1_SAMPLE), "--detection"],
        ["audit", str(V1_SAMPLE), "--trajectory", "2", "--match", "m1", "--round", "1"],
        ["replay", str(V1_SAMPLE), "--out", str(tmp_path / "v1.rrd"), "-q"],
    ):
        assert main(argv) == 0, argv
    out = capsys.readouterr().out
    assert "m2" in out and "demo" in out
    assert (tmp_path / "v1.rrd").stat().st_size > 0
    cut = tmp_path / "cut.mcap"
    data = V1_SAMPLE.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert main(["recover", str(cut), "-o", str(tmp_path / "fixed.mcap")]) == 0
    with open_recording(tmp_path / "fixed.mcap") as rec:
        kept = list(rec.demos())
    with open_recording(V1_SAMPLE) as rec:
        demos = list(rec.demos())[: len(kept)]
    assert kept and all(
        a.obs.tobytes() == b.obs.tobytes() for a, b in zip(kept, demos, strict=True)
    )


def test_upgrade_rewrites_a_version_1_recording_with_the_same_records(tmp_path, capsys):
    new = tmp_path / "new.mcap"
    assert main(["upgrade", str(V1_SAMPLE), "-o", str(new)]) == 0
    assert "messages" in capsys.readouterr().out
    with open_recording(V1_SAMPLE) as old_rec, open_recording(new) as new_rec:
        assert new_rec.format_version == "2"
        assert old_rec.metadata()["lfd_arena.run"] == new_rec.metadata()["lfd_arena.run"]
        old, upgraded = list(old_rec.entries()), list(new_rec.entries())
    assert len(old) == len(upgraded)
    for a, b in zip(old, upgraded, strict=True):
        assert (a.topic, a.match, a.round, a.role, a.learner) == (
            b.topic, b.match, b.round, b.role, b.learner,
        )  # fmt: skip
        _same_records(a.record, b.record)
    assert new.stat().st_size < V1_SAMPLE.stat().st_size  # demos refer to the pool


@pytest.mark.parametrize("case", ["exists", "missing", "not-mcap"])
def test_upgrade_refuses_bad_input_in_one_line(tmp_path, capsys, case):
    src, dst = V1_SAMPLE, tmp_path / "new.mcap"
    if case == "exists":
        dst.write_bytes(b"keep me")
    elif case == "missing":
        src = tmp_path / "nope.mcap"
    else:
        src = tmp_path / "text.mcap"
        src.write_text("not a recording\n")
    assert main(["upgrade", str(src), "-o", str(dst)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert dst.read_bytes() == b"keep me" if case == "exists" else not dst.exists()
    assert not list(tmp_path.glob(".new.mcap*"))  # no temporary file left
