"""Output and run directories: never silently overwritten, claimed and locked by one run at
a time, and removed again when a run wrote nothing (files: :func:`recordings.write_atomic`)."""

from __future__ import annotations

import errno
import fcntl
import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "LOCK",
    "OutOfSpace",
    "claim_run_dir",
    "discard_run_dir",
    "disk_full",
    "first_missing",
    "lock_run_dir",
    "out_of_space",
    "prepare_out_dir",
    "unlock_run_dir",
]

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


LOCK = ".lfd-arena.lock"
"""A run holds an exclusive lock on this file of its directory while it runs (released by
the system if the process dies, so a killed run can be resumed)."""


def lock_run_dir(out: Path) -> int:
    """Lock ``out`` for this run; a one-line error if another run holds it."""
    fd = os.open(out / LOCK, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ValueError(
            f"{str(out)!r} is in use by another lfd-arena run; choose another "
            f"--run-id or wait for it to finish"
        ) from None
    return fd


def unlock_run_dir(out: Path, fd: int) -> None:
    """Release the lock of :func:`lock_run_dir` (and remove its file)."""
    (out / LOCK).unlink(missing_ok=True)
    os.close(fd)


def first_missing(path: Path) -> Path | None:
    """The highest ancestor of ``path`` (or ``path`` itself) that does not exist yet."""
    missing = None
    for p in [path, *path.parents]:
        if p.exists():
            break
        missing = p
    return missing


def claim_run_dir(
    parent: Path, run_id: str, *, marker: str, overwrite: bool
) -> tuple[Path, Path | None]:
    """The run's directory ``parent/run_id``, created (refused if it holds a run: a file
    ``marker``, unless ``overwrite``), and the highest directory this call created (None
    if the run directory existed).

    Without a ``run_id`` the id is the start time; runs started in the same second claim
    distinct directories (``<time>``, ``<time>-2``, ...: creating a directory is atomic)."""
    if run_id:
        target = Path(parent) / run_id
        created = first_missing(target.absolute())
        return prepare_out_dir(target, marker=marker, overwrite=overwrite), created
    parent = Path(parent)
    created = first_missing(parent.absolute())
    prepare_out_dir(parent, marker=marker, overwrite=False)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for k in range(1, 1000):
        target = parent / (stamp if k == 1 else f"{stamp}-{k}")
        try:
            target.mkdir()
        except FileExistsError:
            continue
        return prepare_out_dir(target, marker=marker, overwrite=False), created or target.absolute()
    raise ValueError(f"too many runs started at {stamp} in {str(parent)!r}")


def discard_run_dir(out: Path, created: Path | None, files: Sequence[str]) -> None:
    """Remove what a run that completed nothing wrote (its ``files`` in ``out`` and its
    :data:`LOCK`), and the directories it created (up to ``created``) when they are empty."""
    for name in files:
        (out / name).unlink(missing_ok=True)
    (out / LOCK).unlink(missing_ok=True)
    if created is None:
        return
    for p in [out.absolute(), *out.absolute().parents]:
        try:
            p.rmdir()
        except OSError:
            return
        if p == created:
            return
