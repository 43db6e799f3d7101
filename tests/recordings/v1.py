"""Recordings of format version 1, as the writer of that version made them: every
trajectory whole, every array raw, version 1 in every message, every channel and the format
record, and the version-1 schemas (taken from ``data/v1-sample.mcap``, a file that writer
wrote). For the tests that a reader of today reads, audits, replays, recovers, upgrades and
resumes such files."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from recordings.convert import write_entry
from recordings.reader import open_recording
from recordings.records import Entry
from recordings.schema import message_class
from recordings.writer import FORMAT_METADATA, LIBRARY, RecordingWriter

__all__ = ["V1_SAMPLE", "v1_schemas", "write_version_1"]

V1_SAMPLE = Path(__file__).parent / "data" / "v1-sample.mcap"
"""Written by the version-1 writer: ``write_sample_run(path, matches=("m0", "m1", "m2"),
rounds=3, demos=6)`` of ``tests/recordings/factories.py``."""


def v1_schemas() -> dict[str, bytes]:
    """Schema name -> the ``FileDescriptorSet`` the version-1 writer embedded."""
    with open(V1_SAMPLE, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return {s.name: s.data for s in summary.schemas.values()}


def write_version_1(src: Path, dst: Path, *, until: Callable[[Entry], bool] | None = None) -> int:
    """The records of ``src`` (any readable version) as a version-1 file ``dst``, in write
    order; ``until``: stop after the first entry it accepts. Returns the messages written."""
    plain = dst.with_name(dst.name + ".plain")
    n = 0
    with open_recording(src) as rec, RecordingWriter(plain, compact=False) as w:
        for name, data in rec.metadata_records():
            if name != FORMAT_METADATA:
                w.write_metadata(name, data)
        for entry in rec.entries():
            write_entry(w, entry)
            n += 1
            if until is not None and until(entry):
                break
    _restamp(plain, dst)
    plain.unlink()
    return n


def _restamp(plain: Path, dst: Path) -> None:
    """``plain`` (raw arrays, no references) with version 1 written where version 2 was."""
    schemas = v1_schemas()
    with open(plain, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        w = McapWriter(out, compression=CompressionType.ZSTD)
        w.start(profile="", library=LIBRARY)
        for record in reader.iter_metadata():
            data = dict(record.metadata)
            if record.name == FORMAT_METADATA:
                data.update(format_version="1", schema_version="1")
            w.add_metadata(record.name, data)
        sids: dict[str, int] = {}
        cids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in cids:
                if schema.name not in sids:
                    sids[schema.name] = w.register_schema(
                        schema.name, "protobuf", schemas[schema.name]
                    )
                cids[channel.id] = w.register_channel(
                    channel.topic, "protobuf", sids[schema.name], {"schema_version": "1"}
                )
            msg = message_class(schema.name).FromString(message.data)
            msg.schema_version = 1
            w.add_message(
                cids[channel.id],
                log_time=message.log_time,
                data=msg.SerializeToString(),
                publish_time=message.publish_time,
                sequence=message.sequence,
            )
        w.finish()
