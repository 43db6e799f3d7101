"""Damage real MCAP recordings, one record kind at a time (helpers of the fuzz tests).

Records are found by the MCAP framing (``mcap.opcode.Opcode`` byte + uint64 length, after
the 8 magic bytes); a chunk's records (schemas, channels, messages) are found the same way
inside its decompressed payload. Every mutation is a pure function of the bytes and a
seeded ``random.Random``, so a corpus built from one seed is the same on every run.

The chunk surgery helpers (:func:`with_chunk`) rebuild one chunk around changed content
with a valid CRC, so that a mutation reaches the decoder behind the CRC check; the plain
byte mutations (:func:`flip`, :func:`delete`, :func:`insert`) leave every checksum as it
was.
"""

from __future__ import annotations

import dataclasses
import io
import random
import struct
import zlib
from typing import Any

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import breakup_chunk

__all__ = [
    "MAGIC",
    "Span",
    "delete",
    "flip",
    "insert",
    "layout",
    "lz4_content_size",
    "messages",
    "put",
    "with_chunk",
    "zstd_content_size",
]

MAGIC = b"\x89MCAP0\r\n"
_NAMES = {int(op): op.name.lower() for op in Opcode}


@dataclasses.dataclass(frozen=True)
class Span:
    """One record: ``kind`` (``chunk``, ``message_index``, ..., or ``magic`` for the 8
    magic bytes at either end), its bytes ``[start, end)`` including opcode and length."""

    kind: str
    start: int
    end: int

    @property
    def body(self) -> int:
        """Where the record's fields start (after opcode and length)."""
        return self.start if self.kind == "magic" else self.start + 9


def kind_of(opcode: int) -> str:
    return _NAMES.get(opcode, f"opcode_{opcode:#04x}")


def layout(data: bytes, *, start: int = 8, inner: bool = False) -> list[Span]:
    """Every complete record of ``data`` in order (from ``start``: 8 after the leading magic;
    ``inner``: the records of a decompressed chunk payload, from 0, no magic)."""
    spans = [] if inner else [Span("magic", 0, len(MAGIC))]
    pos = 0 if inner else start
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        end = pos + 9 + length
        if end > len(data):
            break
        spans.append(Span(kind_of(opcode), pos, end))
        pos = end
        if opcode == Opcode.FOOTER and not inner:
            if data[pos : pos + len(MAGIC)] == MAGIC:
                spans.append(Span("magic", pos, pos + len(MAGIC)))
            break
    return spans


# -- byte mutations -------------------------------------------------------------------------


def flip(data: bytes, at: int, mask: int = 0xFF) -> bytes:
    buf = bytearray(data)
    buf[at] ^= mask or 0xFF
    return bytes(buf)


def delete(data: bytes, at: int, n: int = 1) -> bytes:
    return data[:at] + data[at + n :]


def insert(data: bytes, at: int, blob: bytes) -> bytes:
    return data[:at] + blob + data[at:]


def put(data: bytes, at: int, fmt: str, value: int) -> bytes:
    """``data`` with the little-endian field ``fmt`` (``<Q``, ``<I``, ...) at ``at`` set."""
    buf = bytearray(data)
    struct.pack_into(fmt, buf, at, value)
    return bytes(buf)


def random_blob(rng: random.Random, n: int) -> bytes:
    return bytes(rng.randrange(256) for _ in range(n))


# -- chunks ---------------------------------------------------------------------------------


def read_chunk(data: bytes, span: Span) -> Chunk:
    return Chunk.read(ReadDataStream(io.BytesIO(data[span.body : span.end])))


def payload(chunk: Chunk) -> bytes:
    """The decompressed records of an intact chunk."""
    if chunk.compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(chunk.data)
    if chunk.compression == "lz4":
        return lz4.frame.decompress(chunk.data)
    return chunk.data


def compress(raw: bytes, compression: str) -> bytes:
    if compression == "zstd":
        return zstandard.ZstdCompressor().compress(raw)
    if compression == "lz4":
        return lz4.frame.compress(raw)
    return raw


def chunk_bytes(chunk: Chunk) -> bytes:
    builder = RecordBuilder()
    chunk.write(builder)
    return bytes(builder.end())


def with_chunk(
    data: bytes,
    span: Span,
    *,
    raw: bytes | None = None,
    compression: str | None = None,
    compressed: bytes | None = None,
    crc: int | None = None,
    uncompressed_size: int | None = None,
) -> bytes:
    """``data`` with the chunk at ``span`` rebuilt: its payload ``raw`` (default: as it was)
    compressed with ``compression`` (default: as it was), or exactly ``compressed``; the
    CRC and size of ``raw`` unless ``crc`` / ``uncompressed_size`` are given (0: no CRC).
    The data section's CRC is recomputed when the file has one."""
    old = read_chunk(data, span)
    raw = payload(old) if raw is None else raw
    compression = old.compression if compression is None else compression
    new = dataclasses.replace(
        old,
        compression=compression,
        data=compress(raw, compression) if compressed is None else compressed,
        uncompressed_crc=zlib.crc32(raw) if crc is None else crc,
        uncompressed_size=len(raw) if uncompressed_size is None else uncompressed_size,
    )
    return fix_data_crc(data[: span.start] + chunk_bytes(new) + data[span.end :])


def fix_data_crc(data: bytes) -> bytes:
    """Recompute the data-end record's CRC of the data section, if it has one (not 0)."""
    for span in layout(data):
        if span.kind == "data_end":
            (old,) = struct.unpack_from("<I", data, span.body)
            if old == 0:
                return data
            return put(data, span.body, "<I", zlib.crc32(data[: span.start]))
    return data


def zstd_content_size(frame: bytes, size: int) -> bytes:
    """A zstd frame whose header claims ``size`` decompressed bytes (an 8-byte content
    size field), its blocks unchanged."""
    fhd = frame[4]
    single = (fhd >> 5) & 1
    dict_len = (0, 1, 2, 4)[fhd & 3]
    fcs_len = (single, 2, 4, 8)[fhd >> 6]
    head = 5 + (0 if single else 1) + dict_len
    new_fhd = (3 << 6) | (fhd & 0x3F)
    return (
        frame[:4]
        + bytes([new_fhd])
        + frame[5:head]
        + struct.pack("<Q", size)
        + frame[head + fcs_len :]
    )


def lz4_content_size(raw: bytes, size: int) -> bytes:
    """An lz4 frame of ``raw`` whose header claims ``size`` content bytes (with a valid
    header checksum, so that the decoder believes it)."""
    frame = bytearray(lz4.frame.compress(raw, store_size=True, content_checksum=False))
    struct.pack_into("<Q", frame, 6, size)
    frame[14] = (_xxh32(bytes(frame[4:14])) >> 8) & 0xFF
    return bytes(frame)


_P = (2654435761, 2246822519, 3266489917, 668265263, 374761393)
_M = 0xFFFFFFFF


def _rotl(x: int, r: int) -> int:
    return ((x << r) | (x >> (32 - r))) & _M


def _xxh32(data: bytes) -> int:
    """XXH32 with seed 0 of a short input (< 16 bytes: the lz4 frame descriptor)."""
    assert len(data) < 16
    h = (_P[4] + len(data)) & _M
    i = 0
    while i + 4 <= len(data):
        (lane,) = struct.unpack_from("<I", data, i)
        h = (_rotl((h + lane * _P[2]) & _M, 17) * _P[3]) & _M
        i += 4
    for b in data[i:]:
        h = (_rotl((h + b * _P[4]) & _M, 11) * _P[0]) & _M
    h ^= h >> 15
    h = (h * _P[1]) & _M
    h ^= h >> 13
    h = (h * _P[2]) & _M
    return h ^ (h >> 16)


# -- what an undamaged file holds ----------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Msg:
    """A message as read back: its topic and every field but the channel id."""

    topic: str
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


def messages(data: bytes) -> list[tuple[int, Msg]]:
    """Every message of an intact file, in file order, with the end offset of the top-level
    record holding it (its chunk, or the message record itself)."""
    topics: dict[int, str] = {}
    out: list[tuple[int, Msg]] = []
    for span in layout(data):
        body = data[span.body : span.end]
        records: list[Any]
        if span.kind == "chunk":
            records = breakup_chunk(read_chunk(data, span), validate_crc=True)
        elif span.kind == "channel":
            records = [Channel.read(ReadDataStream(io.BytesIO(body)))]
        elif span.kind == "message":
            records = [Message.read(ReadDataStream(io.BytesIO(body)), len(body))]
        elif span.kind == "data_end":
            break
        else:
            continue
        for rec in records:
            if isinstance(rec, Channel):
                topics.setdefault(rec.id, rec.topic)
            elif isinstance(rec, Message):
                msg = Msg(
                    topics.get(rec.channel_id, "?"),
                    rec.sequence,
                    rec.log_time,
                    rec.publish_time,
                    bytes(rec.data),
                )
                out.append((span.end, msg))
    return out


def first_difference(a: bytes, b: bytes) -> int:
    """The offset of the first byte where ``a`` and ``b`` differ (the shorter length if one
    is a prefix of the other)."""
    n = min(len(a), len(b))
    lo, hi = 0, n
    while lo < hi:  # the common prefix, by halves (bytes compare in C)
        mid = (lo + hi + 1) // 2
        if a[:mid] == b[:mid]:
            lo = mid
        else:
            hi = mid - 1
    return lo
