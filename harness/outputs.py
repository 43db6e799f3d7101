"""Output directories and files that are never half-written or silently overwritten."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["prepare_out_dir", "write_atomic"]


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
    """Write to a temporary file beside ``path``, then rename over it."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file normal permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
