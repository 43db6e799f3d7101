"""Output directories and files that are never half-written or silently overwritten."""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

__all__ = ["OutOfSpace", "disk_full", "out_of_space", "prepare_out_dir", "write_atomic"]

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


def prepare_out_dir(out: Path, *, marker: str, overwrite: bool) -> Path:
    """Create ``out`` (or reuse it) and check it is writable.

    Refuses a directory that already holds a result (``marker``) unless ``overwrite``.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output path {str(out)!r} exists and is not a directory")
    if (out / marker).exists() and not overwrite:
        raise ValueError(f"{str(out)!r} already holds a run ({marker}); pass --overwrite to replace it")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-", delete=True)
        probe.close()
    except OSError as exc:
        raise ValueError(f"output directory {str(out)!r} is not writable: {exc.strerror}") from exc
    return out


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write to a temporary file beside ``path``, then rename over it: ``path`` is either
    absent (or the earlier version) or complete, also when the disk fills up (the error
    then names ``path``)."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    except OSError as exc:
        raise _named(exc, path) from None
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file normal permissions
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise _named(exc, path) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _named(exc: OSError, path: Path) -> OSError:
    """The same error, its message naming the file that could not be written."""
    if exc.errno is None:
        return exc
    return OSError(exc.errno, f"{path}: cannot write: {exc.strerror or exc}")
