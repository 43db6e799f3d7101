"""Write one run to one MCAP file: :class:`RecordingWriter`.

A writer is **not thread-safe**: write to a file from one place (one thread, one actor). A
write from a second thread while another is in progress raises ``RuntimeError``.

Flush policy: the mcap writer keeps the current chunk in memory (at most ``chunk_size``
bytes before it is compressed and written). Every ``flush_every_messages`` messages, or on
the first write at least ``flush_every_seconds`` after the previous flush, the writer
closes the chunk in progress, writes it with its message index and flushes the file, so a
process killed mid-run loses at most that window (``lfd-arena recover`` rebuilds the rest).
The time check runs on writes: there is no background thread.

A write that fails (the disk is full, an I/O error) raises
:class:`~recordings.errors.RecordingWriteError` (an ``OSError`` with the system's errno and
a one-line message naming the file), and ends the writer: nothing more is written to the file,
so it holds every chunk flushed before the failure and then at most a cut-off record
(``lfd-arena recover`` keeps the former).
"""

from __future__ import annotations

import atexit
import json
import os
import platform
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

from components.types import EvalStats, Modification, PartitionDecision, RoundOutcome, Trajectory
from recordings import codec
from recordings.delta import CleanIndex, TrajectoryRef, delta_of, resolve
from recordings.errors import RecordingError, RecordingWriteError
from recordings.provenance import (
    FORMAT_METADATA,
    LIBRARY,
    RUN_METADATA,
    iso_time,
    package_versions,
)
from recordings.records import EvalEpisode, MatchEvent
from recordings.schema import SCHEMA_VERSION, TOPIC_TYPES, file_descriptor_set, schema_name

__all__ = ["FORMAT_METADATA", "LIBRARY", "RUN_METADATA", "RecordingWriter", "package_versions"]


def _resource_errno(exc: OSError) -> bool:
    """Whether ``exc`` is the machine's fault (full disk or quota, I/O error), not the
    input's."""
    import errno

    return exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG)


def _as_str(value: Any) -> str:
    if isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True, default=str)


class RecordingWriter:
    """Writes records of one run to an MCAP file (protobuf, zstd chunks).

    :param path: output file; created or truncated.
    :param flush_every_messages: flush after this many messages (``None`` or 0: never by count).
    :param flush_every_seconds: flush on the first write this long after the last flush
        (``None`` or 0: never by time).
    :param chunk_size: uncompressed bytes after which a chunk is closed anyway (the bound on
        the in-memory buffer).
    :param config: if given, written at once as the ``lfd_arena.run`` metadata record
        (see :meth:`write_run_config`).
    :param fsync: also ``os.fsync`` on every flush (survives power loss, not just a crash).
    :param compact: write a copy of a clean trajectory, and a demonstration whose clean
        original its match holds, as references (:mod:`recordings.delta`), and states and
        paths delta-coded (:mod:`recordings.arrays`); False: every trajectory whole and every
        array raw, as format version 1 did (what the format benchmark compares with).

    Use it as a context manager: leaving the block, also by an exception or Ctrl-C, calls
    :meth:`finish`, which writes the summary and footer; it is idempotent.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        flush_every_messages: int | None = 256,
        flush_every_seconds: float | None = 5.0,
        chunk_size: int = 1 << 20,
        config: Mapping[str, Any] | None = None,
        fsync: bool = False,
        compact: bool = True,
    ) -> None:
        if flush_every_messages is not None and flush_every_messages < 0:
            raise RecordingError(f"flush_every_messages must be >= 0, got {flush_every_messages}")
        if flush_every_seconds is not None and not flush_every_seconds >= 0:
            raise RecordingError(f"flush_every_seconds must be >= 0, got {flush_every_seconds}")
        if chunk_size < 1:
            raise RecordingError(f"chunk_size must be >= 1, got {chunk_size}")
        self._path = Path(path)
        self._flush_n = int(flush_every_messages or 0)
        self._flush_s = float(flush_every_seconds or 0.0)
        self._fsync = bool(fsync)
        self._lock = threading.Lock()
        self._busy = False
        self._deferred_signal: int | None = None
        self._old_handlers: dict[int, Any] = {}
        self._finished = False
        self._sequence = 0
        self._last_time = 0
        self._unflushed = 0
        self._last_flush = time.monotonic()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._failed: OSError | None = None
        self._compact = bool(compact)
        self._clean = CleanIndex()
        try:
            self._fh = open(self._path, "wb")
        except OSError as exc:
            if _resource_errno(exc):  # e.g. a full disk: not a mistake in the input
                raise RecordingWriteError(
                    exc.errno, f"{self._path}: cannot create: {exc.strerror}"
                ) from None
            raise RecordingError(f"{self._path}: cannot create: {exc.strerror or exc}") from None
        self._mcap = _McapWriter(
            self._fh,
            chunk_size=chunk_size,
            compression=CompressionType.ZSTD,
            enable_crcs=True,
        )
        self._started_ns = time.time_ns()
        try:
            self._mcap.start(profile="", library=LIBRARY)
            self._mcap.add_metadata(
                FORMAT_METADATA,
                {
                    "format_version": str(SCHEMA_VERSION),
                    "schema_version": str(SCHEMA_VERSION),
                    "message_encoding": "protobuf",
                    "schema_package": "lfd_arena",
                    "created_at": iso_time(self._started_ns),
                    "library": LIBRARY,
                },
            )
            self._flush_file()
        except OSError as exc:
            raise self._fail(exc) from None
        atexit.register(self.finish)
        if config is not None:
            self.write_run_config(config)

    # -- properties ---------------------------------------------------------------------

    @property
    def path(self) -> Path:
        return self._path

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def messages_written(self) -> int:
        return self._sequence

    @property
    def failed(self) -> OSError | None:
        """The error of the write that ended the writer (None if none failed)."""
        return self._failed

    # -- records ------------------------------------------------------------------------

    def write_trajectory(
        self, traj: Trajectory, *, role: str = "pool", match: str = "", round: int = 0
    ) -> int:
        """A trajectory of the clean pool (``role="pool"``) or trusted set (``"trusted"``)
        on ``/pool/clean``. Returns the message's sequence number."""
        if role not in ("pool", "trusted"):
            raise RecordingError(f"role must be 'pool' or 'trusted', got {role!r}")
        digest, owner = self._clean.find(role, traj) if self._compact else (b"", None)
        data = codec.encode_trajectory(
            traj, role=role, match=match, round=round, ref_match=owner, plain=not self._compact
        )
        seq = self._emit("/pool/clean", data)
        if self._compact:  # once written: a reference may point to it
            self._clean.add(match, traj, digest, owner)
        return seq

    def write_demo(
        self, traj: Trajectory, *, match: str = "", round: int = 0, pool: str | None = None
    ) -> int:
        """A demonstration as sent to the learner, on ``/demos``. ``pool``: the match under
        which its clean original was written (default ``match``); when that holds trajectory
        ``traj.id``, the demonstration is written as a reference to it plus the rows that
        differ, if that is smaller (:mod:`recordings.delta`)."""
        pool = match if pool is None else pool
        base = self._clean.get(pool, traj.id) if self._compact else None
        delta = delta_of(base, traj) if base is not None else None
        data = codec.encode_trajectory(
            traj,
            role="demo",
            match=match,
            round=round,
            ref_match=pool if delta is not None else None,
            delta=delta,
            plain=not self._compact,
        )
        return self._emit("/demos", data)

    def write_modification(self, mod: Modification, *, match: str = "", round: int = 0) -> int:
        """Ground truth of one modified demonstration, on ``/modifications``."""
        return self._emit(
            "/modifications", codec.encode_modification(mod, match=match, round=round)
        )

    def write_decision(self, dec: PartitionDecision, *, learner: str = "") -> int:
        """One partition decision (carries its own match and round), on ``/decisions``.
        ``learner`` names a sweep variant whose decisions are not the refereed ones (see
        :func:`recordings.codec.encode_decision`); empty for the refereed decisions."""
        return self._emit("/decisions", codec.encode_decision(dec, learner=learner))

    def write_encoded(self, topic: str, data: bytes) -> int:
        """A message that is already encoded (e.g. copied from another recording) on one of
        the lfd-arena topics; it is checked to decode first."""
        if topic not in TOPIC_TYPES:
            raise RecordingError(f"unknown topic {topic!r}")
        entry = codec.decode(TOPIC_TYPES[topic], data, topic=topic, log_time=0, sequence=0)
        record = entry.record
        if isinstance(record, TrajectoryRef):
            base = self._clean.get(record.ref_match, record.id)
            if base is None:
                raise RecordingError(
                    f"a reference to trajectory {record.id} of match {record.ref_match!r}, "
                    "which this recording does not hold"
                )
            try:
                record = resolve(base, record)
            except ValueError as exc:
                raise RecordingError(f"corrupt reference: {exc}") from None
        seq = self._emit(topic, bytes(data))
        if topic == "/pool/clean" and isinstance(record, Trajectory):
            self._clean.remember(entry.match, entry.role, record)
        return seq

    def holds(self, match: str, traj_id: int) -> bool:
        """Whether a reference to trajectory ``traj_id`` of ``match`` resolves in this file
        (a ``/pool/clean`` trajectory was written under that key)."""
        return self._clean.get(match, traj_id) is not None

    def write_round(self, outcome: RoundOutcome) -> int:
        """The referee's outcome of one round, on ``/rounds``."""
        return self._emit("/rounds", codec.encode_round(outcome))

    def write_eval_episode(self, ep: EvalEpisode) -> int:
        """One evaluation episode with the lander's x/y path, on ``/eval/episodes``."""
        if not isinstance(ep, EvalEpisode):
            raise RecordingError(f"expected an EvalEpisode, got {type(ep).__name__}")
        return self._emit("/eval/episodes", codec.encode_eval_episode(ep, plain=not self._compact))

    def write_eval_stats(
        self, stats: EvalStats, *, match: str = "", round: int = 0, learner: str = ""
    ) -> int:
        """Statistics of one evaluation, on ``/eval/stats``."""
        data = codec.encode_eval_stats(stats, match=match, round=round, learner=learner)
        return self._emit("/eval/stats", data)

    def write_match_event(self, ev: MatchEvent) -> int:
        """Start (``event="start"``) or end (``"end"``) of a match, on ``/matches``."""
        if not isinstance(ev, MatchEvent):
            raise RecordingError(f"expected a MatchEvent, got {type(ev).__name__}")
        return self._emit("/matches", codec.encode_match_event(ev))

    def write_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """An MCAP metadata record; values that are not strings are stored as JSON.

        Metadata records are written to the file at once (outside chunks)."""
        if name == FORMAT_METADATA:
            raise RecordingError(f"metadata name {FORMAT_METADATA!r} is reserved")
        record = {str(k): _as_str(v) for k, v in data.items()}
        with self._guard():
            try:
                self._mcap.add_metadata(str(name), record)
                self._flush_file()
            except OSError as exc:
                raise self._fail(exc) from None

    def write_run_config(self, config: Mapping[str, Any], **extra: Any) -> None:
        """The ``lfd_arena.run`` metadata record: ``config`` (JSON), ``versions`` (JSON of
        package versions), ``started_at`` (ISO 8601 UTC), ``argv`` (JSON), ``host``,
        ``pid``, plus any ``extra`` keys."""
        record: dict[str, Any] = {
            "config": json.dumps(dict(config), sort_keys=True, default=str),
            "versions": json.dumps(package_versions(), sort_keys=True),
            "started_at": iso_time(self._started_ns),
            "argv": json.dumps(sys.argv),
            "host": platform.node(),
            "pid": str(os.getpid()),
        }
        record.update(extra)
        self.write_metadata(RUN_METADATA, record)

    # -- flushing, finishing ------------------------------------------------------------

    def flush(self) -> None:
        """Write the chunk in progress (if it holds messages) and flush the file now."""
        with self._guard():
            try:
                self._flush_now()
            except OSError as exc:
                raise self._fail(exc) from None

    def finish(self) -> None:
        """Close the last chunk, write the summary and footer, close the file. Idempotent
        (after a failed write it does nothing: see :meth:`failed`)."""
        if self._finished:
            return
        self._busy = True  # defer signals while the footer is written
        try:
            self._finished = True
            atexit.unregister(self.finish)
            try:
                self._mcap.finish()
                self._flush_file()
                self._fh.close()
            except OSError as exc:
                raise self._fail(exc) from None
            finally:
                self._restore_signal_handlers()
        finally:
            self._busy = False
        self._raise_deferred()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.finish()

    def install_signal_handlers(
        self, signals: Iterable[int] = (signal.SIGINT, signal.SIGTERM)
    ) -> None:
        """Turn SIGINT into ``KeyboardInterrupt`` and SIGTERM into ``SystemExit(143)``,
        raised between writes, never inside one, so the context manager (or your own
        ``try/finally``) finishes a valid file. Call from the main thread; :meth:`finish`
        restores the previous handlers."""
        if threading.current_thread() is not threading.main_thread():
            raise RecordingError("install_signal_handlers() must be called from the main thread")
        for sig in signals:
            if sig not in self._old_handlers:
                self._old_handlers[sig] = signal.signal(sig, self._on_signal)

    # -- internals ----------------------------------------------------------------------

    def _fail(self, exc: OSError) -> OSError:
        """End the writer after a failed write: nothing more goes to the file (it stays a
        prefix of the recording: its flushed chunks, then at most a cut-off record).
        Returns the error to raise: one line with the path, the errno kept."""
        if self._failed is None:
            text = str(exc).strip().splitlines()
            why = exc.strerror or (text[0] if text else type(exc).__name__)
            self._failed = RecordingWriteError(exc.errno, f"{self._path}: cannot write: {why}")
            self._finished = True
            atexit.unregister(self.finish)
            try:
                self._fh.close()  # may write what the file object still buffers: still a prefix
            except OSError:
                pass
            self._restore_signal_handlers()
        return self._failed

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self._busy:
            self._deferred_signal = signum
            return
        self._raise_for(signum)

    @staticmethod
    def _raise_for(signum: int) -> None:
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)

    def _raise_deferred(self) -> None:
        signum, self._deferred_signal = self._deferred_signal, None
        if signum is not None:
            self._raise_for(signum)

    def _restore_signal_handlers(self) -> None:
        if not self._old_handlers:
            return
        if threading.current_thread() is threading.main_thread():
            for sig, handler in self._old_handlers.items():
                signal.signal(sig, handler)
        self._old_handlers.clear()

    class _Guard:
        def __init__(self, writer: RecordingWriter) -> None:
            self._w = writer

        def __enter__(self) -> None:
            w = self._w
            if w._failed is not None:
                raise RecordingWriteError(
                    w._failed.errno,
                    f"{w._failed.strerror} (the recording was closed by that failed write)",
                )
            if w._finished:
                raise RecordingError(f"{w._path}: recording is already finished")
            if not w._lock.acquire(blocking=False):
                raise RuntimeError(
                    "RecordingWriter is not thread-safe: concurrent write from another thread"
                )
            w._busy = True

        def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
            w = self._w
            w._busy = False
            w._lock.release()
            if exc_type is None:
                w._raise_deferred()

    def _guard(self) -> RecordingWriter._Guard:
        return RecordingWriter._Guard(self)

    def _channel(self, topic: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            short = TOPIC_TYPES[topic]
            sid = self._schemas.get(short)
            if sid is None:
                sid = self._mcap.register_schema(
                    name=schema_name(short), encoding="protobuf", data=file_descriptor_set(short)
                )
                self._schemas[short] = sid
            cid = self._mcap.register_channel(
                topic=topic,
                message_encoding="protobuf",
                schema_id=sid,
                metadata={"schema_version": str(SCHEMA_VERSION)},
            )
            self._channels[topic] = cid
        return cid

    def _emit(self, topic: str, data: bytes) -> int:
        with self._guard():
            try:
                cid = self._channel(topic)
                now = max(time.time_ns(), self._last_time)
                self._last_time = now
                self._mcap.add_message(
                    channel_id=cid,
                    log_time=now,
                    data=data,
                    publish_time=now,
                    sequence=self._sequence + 1,
                )
                self._sequence += 1
                self._unflushed += 1
                if (self._flush_n and self._unflushed >= self._flush_n) or (
                    self._flush_s and time.monotonic() - self._last_flush >= self._flush_s
                ):
                    self._flush_now()
            except OSError as exc:  # a chunk was being written
                raise self._fail(exc) from None
            return self._sequence

    def _flush_now(self) -> None:
        flush: Callable[[], None] | None = getattr(self._mcap, "flush", None)
        if flush is not None:  # mcap >= 1.6
            flush()
        else:  # older mcap: close the chunk in progress by hand
            self._mcap._Writer__finalize_chunk()  # pyright: ignore[reportAttributeAccessIssue]
        self._flush_file()
        self._unflushed = 0
        self._last_flush = time.monotonic()

    def _flush_file(self) -> None:
        self._fh.flush()
        if self._fsync:
            os.fsync(self._fh.fileno())
