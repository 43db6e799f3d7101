"""The error types of the recordings package."""

from __future__ import annotations

__all__ = ["RecordingError", "RecordingWriteError"]


class RecordingError(ValueError):
    """A recording cannot be read, written or recovered as asked.

    The message is always one line and starts with the path when one is involved, so the
    ``lfd-arena`` command can print it as ``lfd-arena: error: ...`` and exit with code 2
    (``RecordingError`` is a ``ValueError``).
    """

    def __init__(self, message: str) -> None:
        one_line = " ".join(str(message).split())
        super().__init__(one_line)


class RecordingWriteError(OSError):
    """Writing a recording failed for a reason of the machine, not of the input: the disk
    is full, the quota is used up, an I/O error. ``errno`` is the system's
    (``errno.ENOSPC`` for a full disk); the message is one line naming the file. The
    writer that raised it is closed, and the file holds every chunk flushed before."""

    def __init__(self, errno: int | None, message: str) -> None:
        super().__init__(errno, " ".join(str(message).split()))

    def __str__(self) -> str:
        return str(self.strerror)

    def __reduce__(self):  # pickled across Ray processes with its one-line message
        return (type(self), (self.errno, self.strerror))
