"""Output directories that are never silently overwritten (files: :func:`recordings.write_atomic`)."""

from __future__ import annotations

import errno
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["OutOfSpace", "disk_full", "out_of_space", "prepare_out_dir"]

DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)


class OutOfSpace(OSError):
    """A run stopped because the file system of its output is full (or the quota is used
    up): a fault of the machine, not of the input, so the ``lfd-arena`` command reports
    it on one line with exit code 1 (not 2). The message says what is kept and how to go
    on."""

    def __init__(self, message: str) -> None:
        super().__init__(errno.ENOSPC, " ".join(message.split()))

    def __str__(self) -> str:
        return str(self.strerror)

    def __reduce__(self):
        return (type(self), (self.strerror,))


def out_of_space(exc: OSError, then: str) -> OutOfSpace:
    """A one-line :class:`OutOfSpace` for the full-disk error ``exc``: which file could not
    be written, then ``then`` (what is kept, how to go on)."""
    if isinstance(exc, OutOfSpace):
        return exc
    text = exc.strerror if exc.strerror else str(exc)
    filename = getattr(exc, "filename", None)
    if filename and str(filename) not in text:
        text = f"{filename}: {text}"
    if "no space" not in text.lower() and "quota" not in text.lower():
        text = f"no space left on device: {text}"
    return OutOfSpace(f"{text}; {then}")


def disk_full(exc: BaseException | None) -> OSError | None:
    """The full-disk error (``ENOSPC`` / ``EDQUOT``) behind ``exc``, if any: ``exc`` itself,
    the error inside a Ray task error (its ``cause``) or one it was raised from."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS:
            cause = getattr(exc, "cause", None)  # a Ray task error that is also an OSError
            return cause if isinstance(cause, OSError) else exc
        exc = getattr(exc, "cause", None) or exc.__cause__ or exc.__context__
    return None


def prepare_out_dir(
    out: Path, *, marker: str | Sequence[str], overwrite: bool, what: str = "a run"
) -> Path:
    """Create ``out`` (or reuse it) and check it is writable.

    Refuses a directory that already holds a result (any file of ``marker``: ``what``)
    unless ``overwrite``.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output path {str(out)!r} exists and is not a directory")
    markers = (marker,) if isinstance(marker, str) else tuple(marker)
    present = [m for m in markers if (out / m).exists()]
    if present and not overwrite:
        raise ValueError(
            f"{str(out)!r} already holds {what} ({', '.join(present)}); pass "
            "--overwrite to replace it"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-", delete=True)
        probe.close()
    except OSError as exc:
        raise ValueError(f"output directory {str(out)!r} is not writable: {exc.strerror}") from exc
    return out
