"""The lfd-arena log format: MCAP schemas, writer, reader, audit and recovery.

See ``recordings/README.md`` for the format (topics, fields, versioning, flush policy).
"""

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
    "open_recording",
    "recover",
]
