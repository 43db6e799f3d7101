"""The records of an MCAP chunk, decompressed with bounded memory: :func:`chunk_records`.

``mcap.stream_reader.breakup_chunk`` decompresses a chunk in one call, and both
decompressors then allocate the output at once at the size a header claims (a zstd frame's
content size, else the chunk's ``uncompressed_size``; an lz4 frame's content size): a
damaged or hostile header of a small file makes them allocate gigabytes. Here the payload
is decompressed in pieces of at most :data:`PIECE` bytes, so memory grows only with what
the data really decompresses to, and never past the chunk's stated size (a payload that
decompresses to more or fewer bytes than stated is corrupt). Then the CRC is checked and
the records are parsed by ``breakup_chunk`` from the decompressed bytes.
"""

from __future__ import annotations

import dataclasses
import struct
import zlib
from collections.abc import Collection, Iterator
from typing import Any

import lz4.frame
import zstandard
from mcap.records import Chunk, Message
from mcap.stream_reader import CRCValidationError, breakup_chunk

from recordings.errors import RecordingError

__all__ = ["PIECE", "chunk_messages", "chunk_records", "decompress"]

PIECE = 1 << 20
"""Largest buffer allocated per decompression step."""
_MIN_WINDOW_LOG = 23
"""zstd windows up to 8 MiB are accepted for any chunk (what compression levels up to 19
use); a larger window only for a chunk that states a larger size (up to zstd's own default
limit, 128 MiB)."""
_MAX_WINDOW_LOG = 27


def chunk_records(chunk: Chunk, *, validate_crc: bool = True) -> list[Any]:
    """The schema, channel and message records of ``chunk``. Raises RecordingError for a
    payload that does not decompress to its stated size, CRCValidationError for a CRC
    mismatch, and whatever ``breakup_chunk`` raises for malformed records."""
    data = _payload(chunk, validate_crc=validate_crc)
    plain = dataclasses.replace(chunk, compression="", data=data, uncompressed_crc=0)
    return breakup_chunk(plain, validate_crc=False)


_OP_MESSAGE = 0x05
_RECORD = struct.Struct("<BQ")  # opcode, record length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def chunk_messages(chunk: Chunk, channels: Collection[int]) -> Iterator[Message]:
    """The message records of ``chunk`` on ``channels``, in order: decompressed and its CRC
    checked as :func:`chunk_records` does, the records walked by their headers alone (only
    the wanted messages are built). For a chunk already checked record by record (a
    :class:`~recordings.reader.Recording` checks every chunk when it opens the file); a
    record running past the chunk's end is a RecordingError."""
    data = _payload(chunk, validate_crc=True)
    off, end = 0, len(data)
    head, fixed = _RECORD.size, _MESSAGE.size
    while off < end:
        if off + head > end:
            raise RecordingError(f"a record header runs past the chunk's end at byte {off}")
        op, length = _RECORD.unpack_from(data, off)
        body = off + head
        off = body + length
        if off > end:
            raise RecordingError(f"a record runs past the chunk's end at byte {body - head}")
        if op != _OP_MESSAGE:
            continue
        if length < fixed:
            raise RecordingError(f"a message record of {length} bytes at byte {body - head}")
        channel, sequence, log_time, publish_time = _MESSAGE.unpack_from(data, body)
        if channel in channels:
            yield Message(
                channel_id=channel,
                log_time=log_time,
                data=data[body + fixed : off],
                publish_time=publish_time,
                sequence=sequence,
            )


def _payload(chunk: Chunk, *, validate_crc: bool) -> bytes:
    """The decompressed payload of ``chunk``, its CRC checked (when it has one)."""
    data = decompress(chunk)
    if validate_crc and chunk.uncompressed_crc != 0:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise CRCValidationError(expected=chunk.uncompressed_crc, actual=crc, record=chunk)
    return data


def decompress(chunk: Chunk) -> bytes:
    """The payload of ``chunk``, exactly ``uncompressed_size`` bytes, or RecordingError."""
    size = chunk.uncompressed_size
    if chunk.compression == "":
        data = bytes(chunk.data)
    elif chunk.compression == "zstd":
        data = _zstd(chunk.data, size)
    elif chunk.compression == "lz4":
        data = _lz4(chunk.data, size)
    else:
        raise RecordingError(f"chunk compressed with unsupported {chunk.compression!r}")
    if len(data) != size:
        got = "more than" if len(data) > size else f"{len(data)} bytes, not"
        raise RecordingError(
            f"chunk payload decompresses to {got} the {size} bytes its record states"
        )
    return data


def _zstd(data: bytes, size: int) -> bytes:
    window_log = min(_MAX_WINDOW_LOG, max(_MIN_WINDOW_LOG, (max(size, 1) - 1).bit_length()))
    dctx = zstandard.ZstdDecompressor(max_window_size=1 << window_log)
    parts: list[bytes] = []
    total = 0
    try:
        with dctx.stream_reader(data) as reader:
            while total <= size:
                piece = reader.read(min(PIECE, size + 1 - total))
                if not piece:
                    break
                parts.append(piece)
                total += len(piece)
    except zstandard.ZstdError as exc:
        raise RecordingError(f"chunk payload is not valid zstd data: {exc}") from None
    return b"".join(parts)


def _lz4(data: bytes, size: int) -> bytes:
    dctx = lz4.frame.LZ4FrameDecompressor()
    parts: list[bytes] = []
    total = 0
    pending = bytes(data)
    try:
        while total <= size and not dctx.eof:
            piece = dctx.decompress(pending, max_length=min(PIECE, size + 1 - total))
            pending = b""
            if not piece:
                break  # the frame is cut off
            parts.append(piece)
            total += len(piece)
    except RuntimeError as exc:  # what the lz4 bindings raise for bad frames
        raise RecordingError(f"chunk payload is not valid lz4 data: {exc}") from None
    return b"".join(parts)
