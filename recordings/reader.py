"""Read a recording back: :func:`open_recording` -> :class:`Recording`.

Opening a file checks all of it once: every record is parsed, every chunk decompressed and
its CRC checked, and the schema versions compared with :data:`recordings.schema.SCHEMA_VERSION`.
Anything wrong (missing, empty, not MCAP, truncated, corrupt, another tool's MCAP, unknown
version) raises :class:`recordings.errors.RecordingError` with a one-line message; no other
exception type escapes from malformed input. The file is memory-mapped while open.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections import Counter
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any, cast

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.records import (
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import CRCValidationError, StreamReader

from components.types import EvalStats, Modification, PartitionDecision, RoundOutcome, Trajectory
from recordings import codec
from recordings._chunks import chunk_messages, chunk_records
from recordings._io import StrictStream, load_bytes
from recordings._resolve import References
from recordings.errors import RecordingError
from recordings.records import Entry, EvalEpisode, MatchEvent
from recordings.schema import (
    PACKAGE,
    READABLE_VERSIONS,
    SCHEMA_VERSION,
    TOPIC_TYPES,
    TOPICS,
    message_class,
    supported_versions,
)
from recordings.summary import MatchSummary, RecordingSummary, match_summaries
from recordings.writer import FORMAT_METADATA, RUN_METADATA

__all__ = ["MatchSummary", "Recording", "RecordingSummary", "open_recording"]

_PREFIX = PACKAGE + "."
_READABLE = frozenset(str(v) for v in READABLE_VERSIONS)


@dataclasses.dataclass
class _ChunkRef:
    start: int
    end: int
    channels: frozenset[int]


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    first = text.splitlines()[0] if text else ""
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


class Recording:
    """An open recording. Use :func:`open_recording`; close it (or use ``with``) when done.

    Iteration yields messages in write order. Filters ``match`` and ``round`` select
    records of one match / one round; ``None`` means all.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._loaded = load_bytes(self.path)
        self._references = References(self._pool_entries, str(self.path))
        try:
            self._scan()
            self._check_lfd_arena()
        except BaseException:
            self._loaded.close()
            raise

    # -- opening ------------------------------------------------------------------------

    def _scan(self) -> None:
        buf = self._loaded.buf
        self.size_bytes = len(buf)
        self._header: Header | None = None
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._metadata: list[tuple[str, dict[str, str]]] = []
        self._items: list[_ChunkRef | Message] = []
        self._counts: Counter[int] = Counter()
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._first_msg: dict[int, Message] = {}
        stream = StrictStream(buf)
        reader = StreamReader(  # a StrictStream reads like a binary file
            cast("IO[bytes]", stream),
            emit_chunks=True,
            validate_crcs=True,
            record_size_limit=len(buf),
        )
        in_data = True
        footer = False
        last_end = 8
        try:
            for record in reader.records:
                end = stream.tell()
                if isinstance(record, Header):
                    self._header = record
                elif isinstance(record, Chunk):
                    if in_data:
                        ids = self._take_records(chunk_records(record))
                        self._items.append(_ChunkRef(last_end, end, frozenset(ids)))
                elif isinstance(record, Schema | Channel | Message):
                    if in_data:
                        self._take_records([record])
                        if isinstance(record, Message):
                            self._items.append(record)
                elif isinstance(record, Metadata):
                    self._metadata.append((record.name, dict(record.metadata)))
                elif isinstance(record, DataEnd):
                    in_data = False
                elif isinstance(record, Footer):
                    footer = True
                last_end = end
        except (EOFError, EndOfFile, RecordLengthLimitExceeded):
            if last_end >= len(buf):
                raise RecordingError(
                    f"{self.path}: incomplete recording: ends after byte {last_end} without a "
                    f"footer (the writer did not finish); try `lfd-arena recover`"
                ) from None
            raise RecordingError(
                f"{self.path}: truncated or corrupt recording: the record at byte {last_end} "
                f"does not end before the end of the file (byte {len(buf)}); "
                "try `lfd-arena recover`"
            ) from None
        except CRCValidationError as exc:
            raise RecordingError(
                f"{self.path}: corrupt recording: the chunk at byte {last_end} fails its "
                f"CRC check ({exc}); try `lfd-arena recover`"
            ) from None
        except RecordingError as exc:
            raise RecordingError(
                f"{self.path}: corrupt recording near byte {last_end}: {exc}"
            ) from None
        except Exception as exc:  # anything the mcap parser raises on malformed input
            raise RecordingError(
                f"{self.path}: corrupt recording near byte {last_end}: {_one_line(exc)}; "
                "try `lfd-arena recover`"
            ) from None
        if self._header is None or not footer:  # pragma: no cover - the parser enforces it
            raise RecordingError(f"{self.path}: corrupt recording: no header or footer")

    def _take_records(self, records: Iterable[Any]) -> set[int]:
        ids: set[int] = set()
        for rec in records:
            if isinstance(rec, Schema):
                if rec.id == 0:
                    raise RecordingError("schema record with the reserved id 0")
                self._schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                if rec.schema_id != 0 and rec.schema_id not in self._schemas:
                    raise RecordingError(
                        f"channel {rec.topic!r} refers to unknown schema {rec.schema_id}"
                    )
                self._channels[rec.id] = rec
            elif isinstance(rec, Message):
                if rec.channel_id not in self._channels:
                    raise RecordingError(f"message on unknown channel {rec.channel_id}")
                ids.add(rec.channel_id)
                self._counts[rec.channel_id] += 1
                self._first_msg.setdefault(rec.channel_id, rec)
                t = rec.log_time
                self._start_ns = t if self._start_ns is None else min(self._start_ns, t)
                self._end_ns = t if self._end_ns is None else max(self._end_ns, t)
        return ids

    def _check_lfd_arena(self) -> None:
        meta = self.metadata()
        ours = [s for s in self._schemas.values() if s.name.startswith(_PREFIX)]
        if FORMAT_METADATA not in meta and not ours:
            topics = sorted({c.topic for c in self._channels.values()})
            shown = ", ".join(topics[:5]) + (", ..." if len(topics) > 5 else "")
            raise RecordingError(
                f"{self.path}: not an lfd-arena recording: no lfd_arena schemas "
                f"(written by {self.library!r}; topics: {shown or 'none'})"
            )
        fmt = meta.get(FORMAT_METADATA, {}).get("format_version")
        if fmt is not None and fmt not in _READABLE:
            raise RecordingError(
                f"{self.path}: unknown recording format version {fmt!r}; this reader supports "
                f"{supported_versions()} (upgrade lfd-arena)"
            )
        self.format_version = fmt or str(SCHEMA_VERSION)
        self._types: dict[int, str] = {}
        for cid, ch in self._channels.items():
            schema = self._schemas.get(ch.schema_id)
            if schema is None or not schema.name.startswith(_PREFIX):
                continue
            short = schema.name[len(_PREFIX) :]
            where = f"{self.path}: channel {ch.topic!r} ({schema.name})"
            if schema.encoding != "protobuf" or ch.message_encoding != "protobuf":
                raise RecordingError(
                    f"{where}: expected protobuf encoding, got schema {schema.encoding!r} / "
                    f"messages {ch.message_encoding!r}"
                )
            version = ch.metadata.get("schema_version")
            if version is not None and version not in _READABLE:
                raise RecordingError(
                    f"{where}: unknown schema version {version!r}; this reader supports "
                    f"{supported_versions()} (upgrade lfd-arena)"
                )
            if short not in codec.DECODABLE:
                continue  # a type this reader does not know: counted, never decoded
            if TOPIC_TYPES.get(ch.topic, short) != short:  # the accessors expect its type
                raise RecordingError(f"{where}: {ch.topic} carries {TOPIC_TYPES[ch.topic]}s only")
            first = self._first_msg.get(cid)
            if first is not None:
                try:
                    got = message_class(short).FromString(first.data).schema_version
                except Exception as exc:
                    raise RecordingError(f"{where}: corrupt message: {_one_line(exc)}") from None
                if got not in READABLE_VERSIONS:
                    raise RecordingError(
                        f"{where}: unknown schema version {got} in its messages; this reader "
                        f"supports {supported_versions()} (upgrade lfd-arena)"
                    )
            self._types[cid] = short

    # -- basic facts --------------------------------------------------------------------

    @property
    def library(self) -> str:
        return self._header.library if self._header is not None else ""

    @property
    def topics(self) -> list[str]:
        """Topics of the file, known ones in the documented order first."""
        present = {c.topic for c in self._channels.values()}
        return [t for t in TOPICS if t in present] + sorted(present - set(TOPICS))

    def message_counts(self) -> dict[str, int]:
        counts: Counter[str] = Counter()
        for cid, ch in self._channels.items():
            counts[ch.topic] += self._counts.get(cid, 0)
        return {t: counts[t] for t in self.topics}

    def metadata(self) -> dict[str, dict[str, str]]:
        """Metadata records by name (the last one wins when a name repeats)."""
        return {name: dict(data) for name, data in self._metadata}

    def metadata_records(self) -> list[tuple[str, dict[str, str]]]:
        """Every metadata record in file order."""
        return [(name, dict(data)) for name, data in self._metadata]

    def run_config(self) -> dict[str, Any] | None:
        """The run configuration of the ``lfd_arena.run`` record, or None."""
        return self._json_field(RUN_METADATA, "config")

    def versions(self) -> dict[str, str] | None:
        """Package versions of the ``lfd_arena.run`` record, or None."""
        return self._json_field(RUN_METADATA, "versions")

    def _json_field(self, name: str, key: str) -> dict[str, Any] | None:
        raw = self.metadata().get(name, {}).get(key)
        if raw is None:
            return None
        try:
            value = json.loads(raw)
        except (ValueError, RecursionError):  # not JSON, or nested too deeply
            value = None
        if not isinstance(value, dict):
            raise RecordingError(f"{self.path}: metadata {name}.{key} is not a JSON object")
        return value

    # -- iteration ----------------------------------------------------------------------

    def _messages(self, topics: Iterable[str] | None) -> Iterator[tuple[Channel, Message]]:
        wanted_topics = None if topics is None else set(topics)
        wanted = {
            cid
            for cid, ch in self._channels.items()
            if cid in self._types and (wanted_topics is None or ch.topic in wanted_topics)
        }
        if not wanted:
            return
        buf = self._loaded.buf
        for item in self._items:
            if isinstance(item, Message):
                if item.channel_id in wanted:
                    yield self._channels[item.channel_id], item
                continue
            if not (item.channels & wanted):
                continue
            try:
                stream = ReadDataStream(
                    cast("IO[bytes]", StrictStream(buf[item.start + 9 : item.end]))
                )
                messages = list(chunk_messages(Chunk.read(stream), wanted))
            except Exception as exc:  # the file changed under us
                raise RecordingError(
                    f"{self.path}: corrupt chunk at byte {item.start}: {_one_line(exc)}"
                ) from None
            for rec in messages:
                yield self._channels[rec.channel_id], rec

    def _decoded_raw(
        self, topics: Iterable[str] | None, match: str | None = None
    ) -> Iterator[tuple[Entry, Message]]:
        """Decoded messages (of ``match`` only, when given: another match's are parsed but
        their records not built)."""
        for ch, msg in self._messages(topics):
            try:
                entry = codec.decode(
                    self._types[ch.id],
                    msg.data,
                    topic=ch.topic,
                    log_time=msg.log_time,
                    sequence=msg.sequence,
                    match=match,
                )
            except RecordingError as exc:
                raise RecordingError(f"{self.path}: {exc}") from None
            if entry is not None:
                yield entry, msg

    def _decoded(
        self, topics: Iterable[str] | None, match: str | None = None
    ) -> Iterator[tuple[Entry, Message]]:
        """Decoded messages, references resolved (:mod:`recordings.delta`)."""
        for entry, msg in self._decoded_raw(topics, match):
            yield self._references.entry(entry), msg

    def _pool_entries(self) -> Iterator[Entry]:
        for entry, _ in self._decoded_raw(["/pool/clean"]):
            yield entry

    def entries(
        self,
        topics: Iterable[str] | str | None = None,
        *,
        match: str | None = None,
        round: int | None = None,
    ) -> Iterator[Entry]:
        """Decoded messages with their context, in write order. ``topics`` selects topics
        (one name or several); unknown and foreign topics are skipped."""
        if isinstance(topics, str):
            topics = [topics]
        for entry, _ in self._decoded(topics, match):
            if round is not None and entry.round != round:
                continue
            yield entry

    def encoded_entries(self) -> Iterator[tuple[Entry, bytes]]:
        """Every lfd-arena message, decoded and as its encoded bytes, in write order
        (for copying records into another recording unchanged)."""
        for entry, msg in self._decoded(None):
            yield entry, bytes(msg.data)

    def trajectories(
        self, role: str | None = None, *, match: str | None = None
    ) -> Iterator[Trajectory]:
        """Clean pool (``role="pool"``) and trusted (``"trusted"``) trajectories."""
        for e in self.entries("/pool/clean", match=match):
            if role is None or e.role == role:
                yield cast(Trajectory, e.record)

    def demos(self, *, match: str | None = None, round: int | None = None) -> Iterator[Trajectory]:
        for e in self.entries("/demos", match=match, round=round):
            yield cast(Trajectory, e.record)

    def modifications(
        self, *, match: str | None = None, round: int | None = None
    ) -> Iterator[Modification]:
        for e in self.entries("/modifications", match=match, round=round):
            yield cast(Modification, e.record)

    def decisions(
        self, *, match: str | None = None, round: int | None = None, learner: str | None = ""
    ) -> Iterator[PartitionDecision]:
        """Partition decisions. ``learner``: ``""`` (the default) the refereed ones (a
        tournament match's learner, a sweep point's refereed variant); a name, the decisions a
        sweep recorded for that other variant; ``None``, every decision."""
        for e in self.entries("/decisions", match=match, round=round):
            if learner is None or e.learner == learner:
                yield cast(PartitionDecision, e.record)

    def decision_learners(self) -> list[str]:
        """The learner names the recorded decisions carry, in first-seen order (``""``, the
        refereed decisions, included when there are any)."""
        return list(dict.fromkeys(e.learner for e in self.entries("/decisions")))

    def rounds(self, *, match: str | None = None) -> Iterator[RoundOutcome]:
        for e in self.entries("/rounds", match=match):
            yield cast(RoundOutcome, e.record)

    def eval_episodes(
        self, *, match: str | None = None, round: int | None = None, learner: str | None = None
    ) -> Iterator[EvalEpisode]:
        for e in self.entries("/eval/episodes", match=match, round=round):
            if learner is None or e.learner == learner:
                yield cast(EvalEpisode, e.record)

    def eval_stats(
        self, *, match: str | None = None, round: int | None = None, learner: str | None = None
    ) -> Iterator[EvalStats]:
        for e in self.entries("/eval/stats", match=match, round=round):
            if learner is None or e.learner == learner:
                yield cast(EvalStats, e.record)

    def match_events(self, *, match: str | None = None) -> Iterator[MatchEvent]:
        for e in self.entries("/matches", match=match):
            yield cast(MatchEvent, e.record)

    # -- summary ------------------------------------------------------------------------

    def summary(self) -> RecordingSummary:
        """What the file holds: sizes, versions, messages per topic, one line per match."""
        return RecordingSummary(
            path=str(self.path),
            size_bytes=self.size_bytes,
            library=self.library,
            format_version=self.format_version,
            messages=self.message_counts(),
            start_ns=self._start_ns,
            end_ns=self._end_ns,
            chunks=sum(isinstance(i, _ChunkRef) for i in self._items),
            matches=match_summaries(self.match_events(), self.rounds()),
            metadata_names=tuple(dict.fromkeys(name for name, _ in self._metadata)),
        )

    # -- lifetime -----------------------------------------------------------------------

    def close(self) -> None:
        self._loaded.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_recording(path: str | os.PathLike[str]) -> Recording:
    """Open and check a recording; raises RecordingError (one line) if it cannot be read."""
    return Recording(path)
