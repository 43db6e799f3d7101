"""The lfd-arena log format: MCAP schemas, writer, reader, audit and recovery (and the one
atomic file output, :func:`write_atomic` / :func:`atomic_path`, the harness uses too).

See ``recordings/README.md`` for the format (topics, fields, versioning, flush policy).
"""

from recordings._io import atomic_path, write_atomic
from recordings.errors import RecordingError, RecordingWriteError
from recordings.reader import Recording, RecordingSummary, open_recording
from recordings.records import Entry, EvalEpisode, MatchEvent
from recordings.recovery import RecoveryReport, recover
from recordings.schema import SCHEMA_VERSION, TOPICS
from recordings.writer import RecordingWriter

__all__ = [
    "SCHEMA_VERSION",
    "TOPICS",
    "Entry",
    "EvalEpisode",
    "MatchEvent",
    "Recording",
    "RecordingError",
    "RecordingSummary",
    "RecordingWriteError",
    "RecordingWriter",
    "RecoveryReport",
    "atomic_path",
    "open_recording",
    "recover",
    "write_atomic",
]
