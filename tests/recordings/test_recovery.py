"""Truncated recordings: every complete chunk is recovered, nothing else."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader

from harness.cli import main
from recordings import RecordingError, open_recording, recover
from tests.recordings.factories import walk_records

CHUNK = 0x06
DATA_END = 0x0F


def _expected_kept(data: bytes, cut: int) -> int:
    """Messages in chunks that end at or before ``cut`` (independent of the recover code)."""
    return sum(n for op, _start, end, n in walk_records(data) if op == CHUNK and end <= cut)


@pytest.fixture
def chunky(sample_run):
    # small chunks so that a recording has many of them
    return sample_run(chunk_size=4096, flush_every_messages=7)


def test_truncation_points_keep_every_complete_chunk(chunky, tmp_path):
    data = chunky.path.read_bytes()
    chunks = [(s, e, n) for op, s, e, n in walk_records(data) if op == CHUNK]
    assert len(chunks) >= 10
    data_end = next(e for op, _s, e, _n in walk_records(data) if op == DATA_END)
    total = sum(n for _, _, n in chunks)
    assert total == len(chunky.written)
    # inside a chunk, exactly at a chunk end, one byte after it, in the middle, near the end
    cuts = {
        chunks[0][0] + 20,
        chunks[2][1],
        chunks[2][1] + 1,
        chunks[len(chunks) // 2][0] + 5,
        len(data) // 2,
        chunks[-1][1] - 1,
        len(data) - 3,
    }
    for cut in sorted(cuts):
        damaged = tmp_path / f"cut{cut}.mcap"
        damaged.write_bytes(data[:cut])
        fixed = tmp_path / f"fixed{cut}.mcap"
        report = recover(damaged, fixed)
        expected = _expected_kept(data, cut)
        assert report.messages_kept == expected, cut
        assert report.chunks_kept == sum(1 for _, e, _ in chunks if e <= cut)
        assert report.complete == (cut >= data_end)
        with open_recording(fixed) as rec:
            entries = list(rec.entries())
            assert rec.metadata()["lfd_arena.run"]
        assert len(entries) == expected
        # exactly the first `expected` records, unchanged
        for e, (topic, record, _ctx) in zip(entries, chunky.written, strict=False):
            assert e.topic == topic and e.record == record
        with open(fixed, "rb") as f:  # and valid for the plain mcap reader
            assert make_reader(f).get_summary().statistics.message_count == expected


def test_recover_complete_file_keeps_everything(chunky, tmp_path):
    report = recover(chunky.path, tmp_path / "copy.mcap")
    assert report.complete and report.messages_kept == len(chunky.written)
    with open_recording(tmp_path / "copy.mcap") as rec:
        assert [e.record for e in rec.entries()] == [r for _, r, _ in chunky.written]


def test_recover_cli(chunky, tmp_path, capsys):
    data = chunky.path.read_bytes()
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(data[: len(data) * 2 // 3])
    fixed = tmp_path / "fixed.mcap"
    assert main(["recover", str(damaged), "-o", str(fixed)]) == 0
    out = capsys.readouterr().out
    kept = _expected_kept(data, len(data) * 2 // 3)
    assert f"recovered {kept} messages" in out
    # never overwrite without --overwrite, and leave the existing file alone
    before = fixed.read_bytes()
    assert main(["recover", str(damaged), "-o", str(fixed)]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and err.count("\n") == 1
    assert fixed.read_bytes() == before
    assert main(["recover", str(damaged), "-o", str(fixed), "--overwrite"]) == 0
    assert list(tmp_path.glob(".*.tmp")) == []


def test_recover_rejects_non_mcap_and_headerless(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not mcap at all")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        recover(bad, tmp_path / "out.mcap")
    magic_only = tmp_path / "magic.mcap"
    magic_only.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(RecordingError, match="no MCAP header"):
        recover(magic_only, tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists()
