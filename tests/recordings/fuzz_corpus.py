"""The fixed-seed corpus of damaged recordings: :func:`build_corpus`.

From one real recording (made by :class:`recordings.writer.RecordingWriter`, zstd chunks)
and two copies of it in other layouts (lz4 chunks; no chunks, so that schemas, channels and
messages are top-level records of the data section), every case is one deterministic
mutation aimed at one record kind:

- ``bytes``: a flipped opcode, length or field byte, a deletion, an insertion or a cut in
  each record (magic, header, metadata, chunk, message index, data end, schema, channel,
  message, statistics, chunk index, metadata index, summary offset, footer);
- ``length``: huge length prefixes (the record's own, and the string, map and payload
  lengths inside it), offsets pointing past the end of the file (chunk index, footer,
  summary offsets), compressed frames claiming gigabytes;
- ``chunk``: damage inside compressed chunks (zstd and lz4 payload bytes, with the CRC kept
  or zeroed) and inside their records, the chunk rebuilt with a valid CRC;
- ``semantic``: well-framed files with a protobuf field of the wrong type, an unknown
  schema or format version, invalid values (:mod:`tests.recordings.fuzz_semantic`).

Each case carries the undamaged file it was made from (``reference``), for the check that
``recover`` keeps every record before the damage.
"""

from __future__ import annotations

import dataclasses
import random
import struct
from collections.abc import Iterator

import zstandard

from tests.recordings import fuzz
from tests.recordings.fuzz import Span
from tests.recordings.fuzz_semantic import rewrite, semantic_cases

__all__ = ["Case", "build_corpus"]


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    family: str
    data: bytes
    reference: bytes

    @property
    def damage_at(self) -> int:
        """Offset of the first byte that differs from the reference."""
        return fuzz.first_difference(self.data, self.reference)


HUGE = (2**64 - 1, 2**63, 2**32 + 1)
"""Huge values for a uint64 length; with each record's file size + 1 (just past the end)."""


def build_corpus(base: bytes, seed: int) -> list[Case]:
    """Every case, in a fixed order, from the real recording ``base`` and ``seed``."""
    rng = random.Random(seed)
    lz4 = rewrite(base, compression="lz4")
    flat = rewrite(base, chunked=False)
    cases = [
        *_byte_cases(base, "zstd", rng, None),
        *_byte_cases(flat, "unchunked", rng, {"schema", "channel", "message", "metadata"}),
        *_length_cases(base, "zstd"),
        *_length_cases(flat, "unchunked", kinds={"schema", "channel", "message"}),
        *_chunk_cases(base, "zstd", rng, inner=True),
        *_chunk_cases(lz4, "lz4", rng, inner=False),
        *_frame_size_cases(base, lz4),
    ]
    same = rewrite(base)
    for name, hooks in semantic_cases():
        cases.append(Case(f"semantic: {name}", "semantic", rewrite(base, hooks), same))
    return cases


def _byte_cases(
    ref: bytes, variant: str, rng: random.Random, kinds: set[str] | None
) -> Iterator[Case]:
    """Damage to every record (of ``kinds``; None: of every kind). The first record of each
    kind: its opcode and a length byte flipped, a field byte flipped, bytes deleted, random
    bytes inserted, the file cut inside it; the others: a field byte flipped, and bytes
    deleted or inserted."""
    seen: set[str] = set()
    for i, span in enumerate(fuzz.layout(ref)):
        if kinds is not None and span.kind not in kinds:
            continue
        first = span.kind not in seen or span.kind == "magic"
        seen.add(span.kind)
        where = f"{variant} {span.kind} #{i} at {span.start}"
        inside = span.start + rng.randrange(span.end - span.start)
        n = rng.randint(1, 8)
        blob = fuzz.random_blob(rng, rng.randint(1, 16))
        resized = [
            (f"{n} bytes deleted at {inside}", fuzz.delete(ref, inside, n)),
            (f"{len(blob)} bytes inserted at {inside}", fuzz.insert(ref, inside, blob)),
        ]
        mutations = []
        if first and span.kind != "magic":
            mutations += [
                ("opcode flipped", fuzz.flip(ref, span.start, rng.randrange(1, 256))),
                (
                    "length byte flipped",
                    fuzz.flip(ref, span.start + 1 + rng.randrange(8), 1 << rng.randrange(8)),
                ),
            ]
        if span.end > span.body:
            at = span.body + rng.randrange(span.end - span.body)
            mutations.append((f"byte {at} flipped", fuzz.flip(ref, at, rng.randrange(1, 256))))
        if first:
            mutations += [*resized, (f"cut at {inside}", ref[:inside])]
        else:
            mutations.append(rng.choice(resized))
        for what, data in mutations:
            yield Case(f"bytes: {where}: {what}", "bytes", data, ref)


def _length_cases(ref: bytes, variant: str, kinds: set[str] | None = None) -> Iterator[Case]:
    """The first record of each kind with a huge record length; its inner length fields and
    offsets set past the end of the file."""
    seen: set[str] = set()
    for span in fuzz.layout(ref):
        if span.kind == "magic" or span.kind in seen or (kinds and span.kind not in kinds):
            continue
        seen.add(span.kind)
        where = f"{variant} {span.kind} at {span.start}"
        for value in (*HUGE, len(ref) - span.start - 9 + 1):
            data = fuzz.put(ref, span.start + 1, "<Q", value)
            yield Case(f"length: {where}: record length {value}", "length", data, ref)
        for field, fmt, value in _inner_fields(ref, span):
            data = fuzz.put(ref, span.body + field, fmt, value)
            yield Case(f"length: {where}: field at +{field} = {value}", "length", data, ref)


def _inner_fields(ref: bytes, span: Span) -> list[tuple[int, str, int]]:
    """(offset in the record's fields, struct format, value): length prefixes set huge and
    offsets set past the end of the file, per record kind (the MCAP record layouts)."""
    past = len(ref) + 1000
    u32 = 2**32 - 1
    if span.kind == "chunk":
        (comp_len,) = struct.unpack_from("<I", ref, span.body + 28)
        return [(16, "<Q", 2**40), (28, "<I", u32), (32 + comp_len, "<Q", 2**63)]
    if span.kind == "schema":
        (name_len,) = struct.unpack_from("<I", ref, span.body + 2)
        (enc_len,) = struct.unpack_from("<I", ref, span.body + 6 + name_len)
        return [(2, "<I", u32), (10 + name_len + enc_len, "<I", u32)]
    return {
        "header": [(0, "<I", u32)],
        "metadata": [(0, "<I", u32)],
        "channel": [(4, "<I", u32)],
        "message": [(2, "<I", 2**31), (6, "<Q", 2**64 - 1)],
        "message_index": [(2, "<I", u32)],
        "statistics": [(0, "<Q", 2**64 - 1), (42, "<I", u32)],
        "chunk_index": [(16, "<Q", past), (24, "<Q", 2**40), (32, "<I", u32)],
        "metadata_index": [(0, "<Q", past), (16, "<I", u32)],
        "summary_offset": [(1, "<Q", past), (9, "<Q", 2**63)],
        "footer": [(0, "<Q", past), (8, "<Q", 2**63), (16, "<I", 0xDEADBEEF)],
        "data_end": [(0, "<I", 0x12345678)],
    }.get(span.kind, [])


def _chunk_cases(ref: bytes, variant: str, rng: random.Random, *, inner: bool) -> Iterator[Case]:
    """Per chunk: a compressed byte flipped (CRC kept, then zeroed), an unknown compression
    (first chunk), and with ``inner`` damage to the records inside it (CRC made valid)."""
    chunks = [s for s in fuzz.layout(ref) if s.kind == "chunk"]
    for n, span in enumerate(chunks):
        old = fuzz.read_chunk(ref, span)
        where = f"{variant} chunk #{n} at {span.start}"
        at = rng.randrange(len(old.data))
        bad = fuzz.flip(old.data, at, rng.randrange(1, 256))
        for crc, what in ((old.uncompressed_crc, "CRC kept"), (0, "CRC zeroed")):
            data = fuzz.with_chunk(
                ref, span, compressed=bad, crc=crc, uncompressed_size=old.uncompressed_size
            )
            yield Case(f"chunk: {where}: compressed byte {at} flipped, {what}", "chunk", data, ref)
        if n == 0:
            for comp in ("brotli", ""):
                data = fuzz.with_chunk(ref, span, compression=comp, compressed=old.data, crc=0)
                yield Case(f"chunk: {where}: compression {comp!r}", "chunk", data, ref)
        if inner:
            yield from _inner_cases(ref, span, where, rng)


def _inner_cases(ref: bytes, span: Span, where: str, rng: random.Random) -> Iterator[Case]:
    raw = fuzz.payload(fuzz.read_chunk(ref, span))
    inner = fuzz.layout(raw, inner=True)
    for span_in in rng.sample(inner, min(3, len(inner))):
        at = span_in.body + rng.randrange(max(1, span_in.end - span_in.body))
        at = min(at, len(raw) - 1)
        label = f"{where}: inner {span_in.kind} at +{span_in.start}"
        unknown = fuzz.put(raw, span_in.start, "<B", 0x80)
        changed = [
            (f"byte +{at} flipped", fuzz.flip(raw, at, rng.randrange(1, 256))),
            (f"{(k := rng.randint(1, 6))} bytes deleted at +{at}", fuzz.delete(raw, at, k)),
            (
                f"bytes inserted at +{at}",
                fuzz.insert(raw, at, fuzz.random_blob(rng, rng.randint(1, 12))),
            ),
            ("record length 2**63", fuzz.put(raw, span_in.start + 1, "<Q", 2**63)),
            ("opcode 0x80 (unknown, skipped)", unknown),
            (f"payload cut at +{at}", raw[:at]),
        ]
        for what, new_raw in rng.sample(changed, 3):
            data = fuzz.with_chunk(ref, span, raw=new_raw)
            yield Case(f"chunk: {label}: {what}, CRC valid", "chunk", data, ref)
    extra = fuzz.insert(raw, inner[-1].end, b"\x81" + struct.pack("<Q", 5) + b"hello")
    data = fuzz.with_chunk(ref, span, raw=extra)
    yield Case(f"chunk: {where}: an unknown record appended, CRC valid", "chunk", data, ref)


def _frame_size_cases(ref: bytes, lz4: bytes) -> Iterator[Case]:
    """Compressed frames whose headers claim 8 GiB and more, and a chunk claiming 8 GiB
    uncompressed around a zstd frame that does not say its size."""
    span = next(s for s in fuzz.layout(ref) if s.kind == "chunk")
    old = fuzz.read_chunk(ref, span)
    raw = fuzz.payload(old)
    for size in (2**33, 2**62):
        data = fuzz.with_chunk(ref, span, compressed=fuzz.zstd_content_size(old.data, size))
        yield Case(f"length: zstd frame content size {size}", "length", data, ref)
    plain = zstandard.ZstdCompressor(write_content_size=False).compress(raw)
    for size in (2**33, len(raw) - 1):
        data = fuzz.with_chunk(ref, span, compressed=plain, uncompressed_size=size)
        yield Case(f"length: zstd frame without size, chunk says {size}", "length", data, ref)
    span4 = next(s for s in fuzz.layout(lz4) if s.kind == "chunk")
    raw4 = fuzz.payload(fuzz.read_chunk(lz4, span4))
    for size in (2**33, 2**62):
        data = fuzz.with_chunk(lz4, span4, compressed=fuzz.lz4_content_size(raw4, size))
        yield Case(f"length: lz4 frame content size {size}", "length", data, lz4)
    data = fuzz.with_chunk(ref, span, uncompressed_size=2**33)
    yield Case(
        "length: chunk uncompressed size 2**33 (zstd frame says its size)", "length", data, ref
    )
    top = next(s for s in fuzz.layout(ref) if s.kind == "chunk" and s.start != span.start)
    data = fuzz.insert(ref, top.start, b"\x80" + struct.pack("<Q", 3) + b"abc")
    yield Case("bytes: zstd unknown record (opcode 0x80) before a chunk", "bytes", data, ref)
