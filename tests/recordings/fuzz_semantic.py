"""Well-framed but wrong recordings for the fuzz tests: a real recording written again with
the ``mcap`` package's writer (valid CRCs, indexes and summary) with one schema, channel,
metadata record or message changed, so that the damage reaches the decoder.

:func:`rewrite` copies a recording record by record (also into another layout: lz4 chunks,
or no chunks at all); :func:`semantic_cases` lists the changes, each a named function of
the copy's hooks. Protobuf changes go through the recording's own message classes, or
through the raw wire format for fields of the wrong wire type (:func:`retype`).
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable
from typing import Any

from mcap.records import Channel, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from recordings.schema import SCHEMA_VERSION, TOPIC_TYPES, message_class

__all__ = ["Hooks", "deterministic", "retype", "rewrite", "semantic_cases"]

Hooks = dict[str, Callable[..., Any]]
"""``message(topic, index, count, data, log_time) -> (data, log_time)`` (index: the
message's position on its topic, count: the topic's messages), ``channel(topic, encoding, metadata) -> (topic, encoding,
metadata)``, ``schema(name, encoding, data) -> (name, encoding, data)``,
``metadata(name, values) -> values``."""

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}


def rewrite(
    data: bytes,
    hooks: Hooks | None = None,
    *,
    compression: str = "zstd",
    chunked: bool = True,
    chunk_size: int = 2048,
    clock: bool = False,
    library: str | None = None,
) -> bytes:
    """``data`` (an intact MCAP file) written again record by record, through ``hooks``;
    with ``clock`` every message's log and publish time made a function of its sequence
    number (before the message hook); ``library``: the header's instead of the file's."""
    hooks = hooks or {}
    out = io.BytesIO()
    w = Writer(
        out, chunk_size=chunk_size, compression=_COMPRESSION[compression], use_chunking=chunked
    )
    schema_ids: dict[int, int] = {}
    channels: dict[int, tuple[int, str]] = {}
    counts: dict[str, int] = {}
    totals = _topic_counts(data)
    for rec in StreamReader(io.BytesIO(data), emit_chunks=False).records:
        if isinstance(rec, Header):
            w.start(profile=rec.profile, library=rec.library if library is None else library)
        elif isinstance(rec, Schema) and rec.id not in schema_ids:
            fields = (rec.name, rec.encoding, rec.data)
            fields = hooks.get("schema", lambda *f: f)(*fields)
            schema_ids[rec.id] = w.register_schema(*fields)
        elif isinstance(rec, Channel) and rec.id not in channels:
            fields = (rec.topic, rec.message_encoding, dict(rec.metadata))
            topic, enc, meta = hooks.get("channel", lambda *f: f)(*fields)
            cid = w.register_channel(topic, enc, schema_ids.get(rec.schema_id, 0), meta)
            channels[rec.id] = (cid, rec.topic)
        elif isinstance(rec, Message):
            cid, topic = channels[rec.channel_id]
            index = counts.get(topic, 0)
            counts[topic] = index + 1
            stamp = _T0 + rec.sequence * 1_000_000 if clock else rec.log_time
            body, log_time = hooks.get("message", lambda t, i, n, d, lt: (d, lt))(
                topic, index, totals[topic], bytes(rec.data), stamp
            )
            w.add_message(cid, log_time, body, stamp if clock else rec.publish_time, rec.sequence)
        elif isinstance(rec, Metadata):
            w.add_metadata(
                rec.name, hooks.get("metadata", lambda n, v: v)(rec.name, dict(rec.metadata))
            )
        elif isinstance(rec, DataEnd):
            break
    w.finish()
    return out.getvalue()


_NEWER = SCHEMA_VERSION + 1  # a version no reader of this code knows
_T0 = 1_700_000_000 * 10**9
_FIXED = {  # what a recording says about when, where and with what it was written
    "lfd_arena.format": {"created_at": "2024-01-01T00:00:00+00:00", "library": "lfd-arena/fuzz"},
    "lfd_arena.run": {
        "versions": '{"python": "3"}',
        "started_at": "2024-01-01T00:00:00+00:00",
        "argv": '["lfd-arena"]',
        "host": "fuzz",
        "pid": "1",
    },
}


def deterministic(data: bytes) -> bytes:
    """A recording of the writer with every value that depends on the machine, the
    installed versions or the time (timestamps, host, pid, argv, versions, library)
    replaced by a fixed one: the same bytes wherever and whenever it is made."""

    def metadata(name: str, values: dict[str, str]) -> dict[str, str]:
        return {**values, **{k: v for k, v in _FIXED.get(name, {}).items() if k in values}}

    return rewrite(data, {"metadata": metadata}, clock=True, library="lfd-arena/fuzz")


def _topic_counts(data: bytes) -> dict[str, int]:
    topics: dict[int, str] = {}
    counts: dict[str, int] = {}
    for rec in StreamReader(io.BytesIO(data), emit_chunks=False).records:
        if isinstance(rec, Channel):
            topics.setdefault(rec.id, rec.topic)
        elif isinstance(rec, Message):
            topic = topics[rec.channel_id]
            counts[topic] = counts.get(topic, 0) + 1
        elif isinstance(rec, DataEnd):
            break
    return counts


# -- protobuf -------------------------------------------------------------------------------


def _varint(value: int) -> bytes:
    value &= (1 << 64) - 1
    out = bytearray()
    while True:
        b = value & 0x7F
        value >>= 7
        if value:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _read_varint(buf: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        b = buf[pos]
        pos += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, pos


def _fields(buf: bytes) -> list[tuple[int, int, bytes]]:
    """(field number, wire type, the field's whole encoding) of a well-formed message."""
    out = []
    pos = 0
    while pos < len(buf):
        start = pos
        tag, pos = _read_varint(buf, pos)
        wire = tag & 7
        if wire == 0:
            _, pos = _read_varint(buf, pos)
        elif wire == 1:
            pos += 8
        elif wire == 2:
            n, pos = _read_varint(buf, pos)
            pos += n
        elif wire == 5:
            pos += 4
        else:  # pragma: no cover - our messages use no groups
            raise ValueError(f"wire type {wire}")
        out.append((tag >> 3, wire, buf[start:pos]))
    return out


_OTHER_WIRE = {0: 2, 1: 0, 2: 0, 5: 2}
_VALUES = {0: _varint(7), 1: b"\x00" * 8, 2: _varint(3) + b"abc", 5: b"\x00" * 4}


def retype(data: bytes, number: int, wire: int | None = None) -> bytes:
    """``data`` with field ``number`` encoded with another wire type (``wire``, default one
    that differs from its own) and a well-formed value of that type."""
    fields = _fields(data)
    own = next((w for n, w, _ in fields if n == number), 0)
    wire = _OTHER_WIRE[own] if wire is None else wire
    kept = b"".join(enc for n, _, enc in fields if n != number)
    return kept + _varint(number << 3 | wire) + _VALUES[wire]


def _proto(topic: str, changes: dict[str, Any]) -> Callable[[bytes], bytes]:
    cls = message_class(TOPIC_TYPES[topic])

    def change(data: bytes) -> bytes:
        msg = cls.FromString(data)
        for name, value in changes.items():
            field = getattr(msg, name)
            if isinstance(value, list):
                del field[:]
                field.extend(value)
            else:
                setattr(msg, name, value)
        return msg.SerializeToString()

    return change


def _on(topic: str, index: int, change: Callable[[bytes], bytes]) -> Hooks:
    """The hook changing message ``index`` (-1: the last) of ``topic``."""

    def message(t: str, i: int, n: int, data: bytes, log_time: int) -> tuple[bytes, int]:
        hit = t == topic and i == (index % n)
        return (change(data) if hit else data), log_time

    return {"message": message}


def _both(first: Hooks, second: Hooks) -> Hooks:
    """Both message changes (of two different messages)."""

    def message(t: str, i: int, n: int, data: bytes, log_time: int) -> tuple[bytes, int]:
        data, log_time = first["message"](t, i, n, data, log_time)
        return second["message"](t, i, n, data, log_time)

    return {"message": message}


def _log_time(topic: str, value: int) -> Hooks:
    def message(t: str, i: int, n: int, data: bytes, log_time: int) -> tuple[bytes, int]:
        return data, (value if t == topic and i == 0 else log_time)

    return {"message": message}


def _meta(name: str, key: str, value: str) -> Hooks:
    return {"metadata": lambda n, v: {**v, key: value} if n == name else v}


def _channel(topic: str, **change: Any) -> Hooks:
    def channel(t: str, enc: str, meta: dict[str, str]) -> tuple[str, str, dict[str, str]]:
        if t != topic:
            return t, enc, meta
        return (
            change.get("rename", t),
            change.get("encoding", enc),
            {**meta, **change.get("meta", {})},
        )

    return {"channel": channel}


def _schema(short: str, **change: Any) -> Hooks:
    full = f"lfd_arena.{short}"

    def schema(name: str, enc: str, data: bytes) -> tuple[str, str, bytes]:
        if name != full:
            return name, enc, data
        return change.get("name", name), change.get("encoding", enc), change.get("data", data)

    return {"schema": schema}


_WIRE_FIELDS = {  # a field of each type per topic: (number, name)
    "/pool/clean": [(1, "schema_version"), (10, "obs_f32"), (13, "ret")],
    "/demos": [(5, "id"), (11, "acts_u8")],
    "/modifications": [(6, "steps"), (10, "sigma")],
    "/decisions": [(12, "verdict"), (8, "occupancy")],
    "/rounds": [(10, "winner"), (7, "n_demos")],
    "/eval/episodes": [(8, "x_f32"), (4, "learner")],
    "/eval/stats": [(5, "returns_f64"), (6, "seeds")],
    "/matches": [(4, "event"), (2, "match")],
}

_VALUE_CHANGES: list[tuple[str, int, dict[str, Any]]] = [
    ("/pool/clean", 0, {"n_steps": 999}),
    ("/pool/clean", 1, {"role": "spy"}),
    ("/demos", 0, {"acts_u8": b"\x09" * 4}),
    ("/demos", -1, {"obs_f32": b"\x00" * 3}),
    ("/demos", 0, {"n_steps": 0, "obs_f32": b"", "acts_u8": b"", "rews_f32": b""}),
    ("/modifications", 0, {"steps": [10**6], "src_steps": [-1], "old_acts": [0], "new_acts": [1]}),
    ("/modifications", 0, {"steps": [-3], "src_steps": [-1], "old_acts": [0], "new_acts": [1]}),
    (
        "/modifications",
        0,
        {"steps": [1, 1], "src_steps": [-1, -1], "old_acts": [0, 0], "new_acts": [1, 1]},
    ),
    ("/modifications", 0, {"steps": [2], "src_steps": [10**9], "old_acts": [0], "new_acts": [1]}),
    ("/modifications", 0, {"sigma": math.nan}),
    ("/modifications", 0, {"steps": [1, 2]}),
    ("/decisions", 0, {"start": 5, "stop": 2}),
    ("/decisions", 1, {"start": 0, "stop": 10**12}),
    ("/decisions", 2, {"verdict": "maybe"}),
    ("/decisions", -1, {"occupancy": math.nan, "frechet": math.inf, "o_thr": -math.inf}),
    ("/decisions", 3, {"traj_id": 2**63 - 1, "partition": -(2**63)}),
    ("/rounds", 0, {"winner": "nobody"}),
    ("/rounds", 0, {"demo_thr": math.nan, "o_thr": math.inf, "mean_reward": math.nan}),
    ("/rounds", 0, {"round": 2**62, "n_demos": -1}),
    ("/eval/episodes", 0, {"x_f32": b"\x00" * 8, "y_f32": b"\x00" * 4}),
    ("/eval/episodes", -1, {"x_f32": b"\x00" * 5}),
    ("/eval/episodes", 0, {"x_f32": b"", "y_f32": b"", "length": -4}),
    ("/eval/episodes", 1, {"seed": 2**63 - 1, "ret": math.nan}),
    ("/eval/stats", 0, {"returns_f64": b"\x00" * 9}),
    ("/eval/stats", 0, {"returns_f64": b"", "seeds": [], "lengths": []}),
    ("/eval/stats", 0, {"seeds": [1, 2, 3]}),
    ("/matches", 0, {"event": "explode"}),
    ("/matches", -1, {"seed": -(2**63), "match": "m0/../\u202e\x00"}),
    ("/demos", 0, {"seed": 2**63 - 1, "id": -(2**63)}),
]


def _bad_utf8(data: bytes) -> bytes:
    """A second ``match`` field (field 2, a string) of bytes that are not UTF-8."""
    return data + _varint(2 << 3 | 2) + _varint(2) + b"\xff\xfe"


def semantic_cases() -> list[tuple[str, Hooks]]:
    """(name, hooks of :func:`rewrite`): every well-framed change of the fuzz corpus."""
    cases: list[tuple[str, Hooks]] = []
    for topic, fields in _WIRE_FIELDS.items():
        for number, name in fields:
            for index in (0, -1):
                cases.append(
                    (
                        f"{topic}[{index}].{name}: wrong wire type",
                        _on(topic, index, lambda d, n=number: retype(d, n)),
                    )
                )
    for topic in TOPIC_TYPES:
        for index in (0, -1):
            change = _proto(topic, {"schema_version": _NEWER})
            cases.append((f"{topic}[{index}]: schema version {_NEWER}", _on(topic, index, change)))
        cases.append((f"{topic}[0].match: invalid UTF-8", _on(topic, 0, _bad_utf8)))
        cases.append((f"{topic}[0]: truncated protobuf", _on(topic, 0, lambda d: d[: len(d) // 2])))
        cases.append(
            (
                f"{topic}: channel schema_version {_NEWER}",
                _channel(topic, meta={"schema_version": str(_NEWER)}),
            )
        )
        cases.append((f"{topic}: channel encoding json", _channel(topic, encoding="json")))
    for topic, index, changes in _VALUE_CHANGES:
        shown = ", ".join(f"{k}={v!r}"[:40] for k, v in changes.items())
        cases.append((f"{topic}[{index}]: {shown}", _on(topic, index, _proto(topic, changes))))
    cases += _file_level_cases()
    return cases


def _file_level_cases() -> list[tuple[str, Hooks]]:
    run = "lfd_arena.run"
    far = {"steps": [10**6], "src_steps": [-1], "old_acts": [0], "new_acts": [1]}
    return [
        (
            "modified step 10**6 inside a decision's partition [0, 10**12)",
            _both(
                _on("/modifications", 0, _proto("/modifications", far)),
                _on("/decisions", 3, _proto("/decisions", {"start": 0, "stop": 10**12})),
            ),
        ),
        (
            "modified step -3 inside a decision's partition [-5, 2)",
            _both(
                _on("/modifications", 0, _proto("/modifications", {**far, "steps": [-3]})),
                _on("/decisions", 3, _proto("/decisions", {"start": -5, "stop": 2})),
            ),
        ),
        ("/rounds[0]: log time 2**64-1", _log_time("/rounds", 2**64 - 1)),
        ("/demos[0]: log time 2**63", _log_time("/demos", 2**63)),
        (f"format version {_NEWER}", _meta("lfd_arena.format", "format_version", str(_NEWER))),
        ("format version ''", _meta("lfd_arena.format", "format_version", "")),
        ("run config not JSON", _meta(run, "config", "{not json")),
        ("run config a list", _meta(run, "config", "[1, 2]")),
        ("run config a string", _meta(run, "config", json.dumps("redecide"))),
        (
            "run config: memory redecide, count 1e999",
            _meta(run, "config", '{"memory": "redecide", "demo_max_rejected": 1e999}'),
        ),
        (
            "run config: memory redecide, beta_hi 'x'",
            _meta(run, "config", '{"memory": "redecide", "beta_hi": "x"}'),
        ),
        (
            "run config: memory redecide, count 'many'",
            _meta(run, "config", '{"memory": "redecide", "demo_max_rejected": "many"}'),
        ),
        ("run config: learners a number", _meta(run, "config", '{"learners": 5}')),
        ("run config nested 100000 deep", _meta(run, "config", "[" * 100_000 + "]" * 100_000)),
        ("versions not JSON", _meta(run, "versions", "\x00")),
        ("schema encoding jsonschema", _schema("RoundOutcome", encoding="jsonschema")),
        (
            "schema renamed to an unknown lfd_arena type",
            _schema("Trajectory", name="lfd_arena.Trajectory2"),
        ),
        ("schema renamed to a foreign type", _schema("PartitionDecision", name="other.Decision")),
        ("schema data garbage", _schema("EvalStats", data=b"\xff" * 40)),
        ("channel /rounds renamed /elsewhere", _channel("/rounds", rename="/elsewhere")),
        ("channel /demos renamed /decisions", _channel("/demos", rename="/decisions")),
    ]
