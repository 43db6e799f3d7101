"""What a recording says about who wrote it: the library string of the MCAP header and the
package versions of the ``lfd_arena.run`` record."""

from __future__ import annotations

import datetime as _dt
import platform
from collections.abc import Iterable
from importlib import metadata as _im

from mcap.writer import LIBRARY_IDENTIFIER as _MCAP_LIBRARY

__all__ = ["FORMAT_METADATA", "LIBRARY", "RUN_METADATA", "iso_time", "package_versions"]


def _lfd_version() -> str:
    try:
        return _im.version("lfd-arena")
    except _im.PackageNotFoundError:
        return "0+unknown"


LIBRARY = f"lfd-arena/{_lfd_version()} {_MCAP_LIBRARY}"
"""Written to the MCAP header's ``library`` field."""
FORMAT_METADATA = "lfd_arena.format"
"""Name of the metadata record that marks a file as an lfd-arena recording."""
RUN_METADATA = "lfd_arena.run"
"""Name of the metadata record with the run configuration and package versions."""

_VERSIONED_PACKAGES = (
    "lfd-arena",
    "numpy",
    "mcap",
    "mcap-protobuf-support",
    "protobuf",
    "torch",
    "ray",
    "gymnasium",
    "stable-baselines3",
    "numba",
    "rerun-sdk",
)


def package_versions(packages: Iterable[str] = _VERSIONED_PACKAGES) -> dict[str, str]:
    """Installed versions (from package metadata, nothing is imported) and Python's."""
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = _im.version(name)
        except _im.PackageNotFoundError:
            continue
    return out


def iso_time(ns: int) -> str:
    """Nanoseconds since the epoch as ISO 8601 UTC, to the millisecond."""
    return _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.UTC).isoformat(timespec="milliseconds")
