"""The reader's filtered reads: ``entries(..., match=M)`` gives what filtering every entry
would, without building the records of other matches; a chunk's wanted messages, read by
their record headers (``recordings._chunks.chunk_messages``), are what mcap's own parser
finds there."""

from __future__ import annotations

import dataclasses

import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

from recordings import RecordingError, open_recording
from recordings._chunks import chunk_messages, chunk_records, decompress
from recordings.schema import TOPICS


def test_entries_of_one_match_are_those_of_every_match_filtered(sample_run):
    run = sample_run(matches=("m0", "m1", "m2"), rounds=3)
    with open_recording(run.path) as rec:
        every = list(rec.entries())
        for match in ("m0", "m1", "m2", "", "nope"):
            for topics in (None, ["/demos"], ["/decisions", "/rounds"], list(TOPICS)):
                got = list(rec.entries(topics, match=match))
                want = [
                    e for e in every if e.match == match and (topics is None or e.topic in topics)
                ]
                assert [(e.topic, e.sequence) for e in got] == [(e.topic, e.sequence) for e in want]
                assert all(a.record == b.record for a, b in zip(got, want, strict=True))
    assert any(e.match == "" for e in every)  # the run-wide pool, which the demos refer to


def test_the_record_headers_give_the_messages_mcap_parses(sample_run):
    run = sample_run(matches=("m0", "m1"), rounds=2)
    with open(run.path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    channels = set(summary.channels)
    seen = 0
    with open(run.path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if type(record).__name__ != "Chunk":
                continue
            want = [r for r in chunk_records(record) if isinstance(r, Message)]
            for wanted in (channels, {min(channels)}, set()):
                got = list(chunk_messages(record, wanted))
                assert got == [m for m in want if m.channel_id in wanted]
            seen += len(want)
    assert seen == len(run.written)


def test_a_record_running_past_its_chunk_is_an_error(sample_run):
    run = sample_run(matches=("m0",), rounds=1)
    with open(run.path, "rb") as f:
        chunk = next(
            r for r in StreamReader(f, emit_chunks=True).records if type(r).__name__ == "Chunk"
        )
    data = decompress(chunk)
    cut = dataclasses.replace(
        chunk, compression="", data=data[:-3], uncompressed_size=len(data) - 3, uncompressed_crc=0
    )
    with pytest.raises(RecordingError, match="past the chunk's end"):
        list(chunk_messages(cut, {1, 2, 3, 4, 5, 6, 7, 8}))
