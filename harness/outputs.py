"""Output directories that are never silently overwritten (files: :func:`recordings.write_atomic`)."""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["prepare_out_dir"]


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
