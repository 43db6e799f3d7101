"""File helpers: a strict in-memory read stream and the one atomic (no-clobber) file output."""

from __future__ import annotations

import contextlib
import errno
import io
import mmap
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from recordings.errors import RecordingError, RecordingWriteError

__all__ = [
    "MCAP_MAGIC",
    "ShortRead",
    "StrictStream",
    "atomic_output",
    "atomic_path",
    "load_bytes",
    "write_atomic",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"


class ShortRead(EOFError):
    """The file ends inside a record."""


class StrictStream:
    """A seekable read-only stream over a buffer whose ``read(n)`` never returns fewer than
    ``n`` bytes: it raises :class:`ShortRead` instead (the mcap readers otherwise accept a
    short read inside a record), and never allocates more than the buffer holds."""

    def __init__(self, buf: Any) -> None:
        self._buf = buf
        self._size = len(buf)
        self._pos = 0

    def read(self, n: int = -1) -> bytes:
        if n is None or n < 0:
            n = self._size - self._pos
        if self._pos + n > self._size:
            raise ShortRead(
                f"file ends at byte {self._size} inside a record "
                f"(wanted {n} bytes at byte {self._pos})"
            )
        out = bytes(self._buf[self._pos : self._pos + n])
        self._pos += n
        return out

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        if whence == io.SEEK_SET:
            pos = offset
        elif whence == io.SEEK_CUR:
            pos = self._pos + offset
        elif whence == io.SEEK_END:
            pos = self._size + offset
        else:
            raise ValueError(f"bad whence {whence}")
        if pos < 0:
            raise ShortRead(f"seek before the start of the file ({pos})")
        self._pos = pos
        return pos

    def tell(self) -> int:
        return self._pos

    def seekable(self) -> bool:
        return True

    def readable(self) -> bool:
        return True

    @property
    def size(self) -> int:
        return self._size


class _Loaded:
    def __init__(self, buf: Any, closer: Any) -> None:
        self.buf = buf
        self._closer = closer

    def close(self) -> None:
        if self._closer is not None:
            with contextlib.suppress(BufferError, ValueError):
                self._closer()
            self._closer = None


def load_bytes(path: str | os.PathLike[str], *, what: str = "recording") -> _Loaded:
    """Map a file read-only; missing, empty, unreadable and non-MCAP files raise
    RecordingError with a one-line message."""
    p = Path(path)
    try:
        fh = open(p, "rb")
    except FileNotFoundError:
        raise RecordingError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{p}: is a directory, not a {what}") from None
    except PermissionError:
        raise RecordingError(f"{p}: permission denied") from None
    except OSError as exc:
        raise RecordingError(f"{p}: cannot open: {exc.strerror or exc}") from None
    with fh:
        size = os.fstat(fh.fileno()).st_size
        if size == 0:
            raise RecordingError(f"{p}: empty file, not an MCAP {what}")
        head = fh.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            raise RecordingError(f"{p}: not an MCAP file (bad magic bytes)")
        try:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except (OSError, ValueError):
            fh.seek(0)
            return _Loaded(fh.read(), None)
    return _Loaded(mm, mm.close)


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str], *, overwrite: bool, suffix: str = ".tmp"
) -> Iterator[Path]:
    """A temporary file next to ``path``, for a writer that takes a file name: moved into
    place when the block ends, removed when it raises. The file exists (empty, with the
    mode a new file gets) when the block starts; ``suffix`` ends its name (e.g. ``.zip``
    for writers that insist on one). On a full disk: :class:`RecordingWriteError` naming
    ``path``, and nothing is left behind.

    Without ``overwrite`` an existing ``path`` is never replaced (checked before writing and
    again, race-free, when the file is moved into place)."""
    dst = Path(path)
    if dst.exists() and not overwrite:
        raise RecordingError(f"{dst}: already exists (pass --overwrite to replace it)")
    if dst.is_dir():
        raise RecordingError(f"{dst}: is a directory")
    parent = dst.parent if str(dst.parent) else Path(".")
    if not parent.is_dir():
        raise RecordingError(f"{parent}: no such directory")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=suffix, dir=parent)
    except OSError as exc:
        full = _full_disk(exc, dst)
        if full is None:
            raise
        raise full from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal mode
        yield tmp
        _move(tmp, dst, overwrite=overwrite)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and (full := _full_disk(exc, dst)) is not None:
            raise full from None
        raise


def _full_disk(exc: OSError, dst: Path) -> RecordingWriteError | None:
    """For a full disk (``ENOSPC`` / ``EDQUOT``): a one-line error naming ``dst``."""
    if isinstance(exc, RecordingWriteError) or exc.errno not in (errno.ENOSPC, errno.EDQUOT):
        return None
    return RecordingWriteError(exc.errno, f"{dst}: cannot write: {exc.strerror}")


@contextlib.contextmanager
def atomic_output(
    path: str | os.PathLike[str], *, overwrite: bool, mode: str = "wb"
) -> Iterator[IO[Any]]:
    """Write to a temporary file next to ``path`` and move it into place on success
    (:func:`atomic_path`, with the file open in ``mode`` and synced to disk first)."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        kwargs: dict[str, Any] = {} if "b" in mode else {"newline": "", "encoding": "utf-8"}
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


def write_atomic(
    path: str | os.PathLike[str], data: str | bytes, *, overwrite: bool = True
) -> None:
    """Write ``data`` (text or bytes) to ``path`` atomically (:func:`atomic_output`)."""
    mode = "wb" if isinstance(data, bytes) else "w"
    with atomic_output(path, overwrite=overwrite, mode=mode) as fh:
        fh.write(data)


def _move(tmp: Path, dst: Path, *, overwrite: bool) -> None:
    if overwrite:
        os.replace(tmp, dst)
        return
    try:
        os.link(tmp, dst)  # fails if dst appeared meanwhile: never clobbers
    except FileExistsError:
        raise RecordingError(f"{dst}: already exists (pass --overwrite to replace it)") from None
    except OSError:  # no hard links on this filesystem
        if dst.exists():
            raise RecordingError(
                f"{dst}: already exists (pass --overwrite to replace it)"
            ) from None
        os.replace(tmp, dst)
        return
    tmp.unlink()
