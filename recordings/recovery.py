"""Rebuild a valid MCAP file from a truncated or damaged one: :func:`recover`.

The damaged file is read record by record with ``mcap.stream_reader.StreamReader``; every
complete, CRC-valid chunk (and every schema, channel, message, metadata and attachment
record before the damage) is written again to a new file with a fresh summary and footer.
Reading stops at the first record that is cut off or corrupt: everything after it is lost.
Works on any MCAP file, not only lfd-arena recordings.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, cast

from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

from recordings._chunks import chunk_records
from recordings._io import StrictStream, atomic_output, load_bytes
from recordings.errors import RecordingError

__all__ = ["RecoveryReport", "recover"]


@dataclasses.dataclass(frozen=True)
class RecoveryReport:
    source: str
    output: str
    messages_kept: int
    chunks_kept: int
    metadata_kept: int
    attachments_kept: int
    messages_dropped: int
    """Messages of intact chunks dropped because their channel or schema was missing."""
    source_bytes: int
    bytes_used: int
    """Offset just past the last record that could be read."""
    complete: bool
    """True when the source was intact (its data section ended normally)."""
    stopped: str
    """Why reading stopped early ('' when complete)."""

    def text(self) -> str:
        head = (
            f"recovered {self.messages_kept} messages in {self.chunks_kept} chunks, "
            f"{self.metadata_kept} metadata and {self.attachments_kept} attachment records "
            f"to {self.output}"
        )
        if self.complete:
            return head + f" (the source was complete, {self.source_bytes} bytes)"
        lost = self.source_bytes - self.bytes_used
        tail = f" (kept the first {self.bytes_used} of {self.source_bytes} bytes, {lost} lost: {self.stopped})"
        if self.messages_dropped:
            tail += f"; {self.messages_dropped} messages without channel dropped"
        return head + tail


class _Copier:
    def __init__(self, writer: _McapWriter) -> None:
        self.w = writer
        self.schemas: dict[int, int] = {}
        self.channels: dict[int, int] = {}
        self.messages = 0
        self.dropped = 0

    def take(self, rec: Any) -> None:
        if isinstance(rec, Schema):
            if rec.id not in self.schemas and rec.id != 0:
                self.schemas[rec.id] = self.w.register_schema(rec.name, rec.encoding, rec.data)
        elif isinstance(rec, Channel):
            if rec.id in self.channels:
                return
            if rec.schema_id == 0:
                sid = 0
            elif rec.schema_id in self.schemas:
                sid = self.schemas[rec.schema_id]
            else:
                return  # its schema was lost: the channel and its messages cannot be kept
            self.channels[rec.id] = self.w.register_channel(
                rec.topic, rec.message_encoding, sid, dict(rec.metadata)
            )
        elif isinstance(rec, Message):
            cid = self.channels.get(rec.channel_id)
            if cid is None:
                self.dropped += 1
                return
            self.w.add_message(
                channel_id=cid,
                log_time=rec.log_time,
                data=rec.data,
                publish_time=rec.publish_time,
                sequence=rec.sequence,
            )
            self.messages += 1


def _why(exc: BaseException, at: int) -> str:
    if isinstance(exc, EOFError | EndOfFile | RecordLengthLimitExceeded):
        return f"the record at byte {at} is cut off"
    text = str(exc).strip().splitlines()
    return (
        f"the record at byte {at} is corrupt ({type(exc).__name__}{': ' + text[0] if text else ''})"
    )


class _Walk:
    """The top-level records of the damaged file, copied one by one: the header starts the
    new file, chunks are opened and their records copied, and reading stops at the data
    end (``complete``) or at a record that cannot be read (``stopped`` says why)."""

    def __init__(self, writer: _McapWriter, src: Path) -> None:
        self.writer = writer
        self.src = src
        self.copier = _Copier(writer)
        self.started = False
        self.complete = False
        self.stopped = ""
        self.chunks = self.metadata = self.attachments = 0
        self.last_end = 8
        """Offset just past the last record read."""

    def run(self, records: Iterator[Any], stream: StrictStream) -> None:
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except Exception as exc:  # the damaged tail
                self.stopped = _why(exc, self.last_end)
                break
            if not self.take(rec, stream.tell()):
                break
        if not self.started:
            raise RecordingError(f"{self.src}: cannot recover: the file has no MCAP header")
        if not self.complete and not self.stopped:  # pragma: no cover - the parser always raises
            self.stopped = "the file ends early"

    def take(self, rec: Any, end: int) -> bool:
        """Copy one record that ends at ``end``; False when reading stops here."""
        writer = self.writer
        if isinstance(rec, Header):
            if not self.started:
                library = f"{rec.library} (recovered by lfd-arena)".strip()
                writer.start(profile=rec.profile, library=library)
                self.started = True
        elif not self.started:
            raise RecordingError(f"{self.src}: cannot recover: the file has no MCAP header")
        elif isinstance(rec, Chunk):
            try:
                inner = chunk_records(rec)
            except Exception as exc:
                self.stopped = _why(exc, self.last_end)
                return False
            for r in inner:
                self.copier.take(r)
            self.chunks += 1
        elif isinstance(rec, Schema | Channel | Message):
            self.copier.take(rec)
        elif isinstance(rec, Metadata):
            writer.add_metadata(rec.name, dict(rec.metadata))
            self.metadata += 1
        elif isinstance(rec, Attachment):
            writer.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
            self.attachments += 1
        elif isinstance(rec, DataEnd | Footer):
            self.last_end = end
            self.complete = True
            return False
        self.last_end = end
        return True


def recover(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    chunk_size: int = 1 << 20,
) -> RecoveryReport:
    """Copy every complete chunk and record of ``src`` into a new valid MCAP file ``dst``.

    ``dst`` is written to a temporary file first and moved into place at the end; an existing
    ``dst`` is never replaced unless ``overwrite``."""
    src_p, dst_p = Path(src), Path(dst)
    if dst_p.exists() and not overwrite:
        raise RecordingError(f"{dst_p}: already exists (pass --overwrite to replace it)")
    loaded = load_bytes(src_p, what="MCAP file")
    try:
        buf = loaded.buf
        stream = StrictStream(buf)
        reader = StreamReader(  # a StrictStream reads like a binary file
            cast("IO[bytes]", stream),
            emit_chunks=True,
            validate_crcs=False,
            record_size_limit=len(buf),
        )
        with atomic_output(dst_p, overwrite=overwrite) as fh:
            writer = _McapWriter(fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
            walk = _Walk(writer, src_p)
            walk.run(iter(reader.records), stream)
            writer.finish()
    finally:
        loaded.close()
    return RecoveryReport(
        source=str(src_p),
        output=str(dst_p),
        messages_kept=walk.copier.messages,
        chunks_kept=walk.chunks,
        metadata_kept=walk.metadata,
        attachments_kept=walk.attachments,
        messages_dropped=walk.copier.dropped,
        source_bytes=stream.size,
        bytes_used=walk.last_end,
        complete=walk.complete,
        stopped=walk.stopped,
    )
