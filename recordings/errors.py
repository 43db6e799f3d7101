"""The one error type of the recordings package."""

from __future__ import annotations

__all__ = ["RecordingError"]


class RecordingError(ValueError):
    """A recording cannot be read, written or recovered as asked.

    The message is always one line and starts with the path when one is involved, so the
    ``lfd-arena`` command can print it as ``lfd-arena: error: ...`` and exit with code 2
    (``RecordingError`` is a ``ValueError``).
    """

    def __init__(self, message: str) -> None:
        one_line = " ".join(str(message).split())
        super().__init__(one_line)
