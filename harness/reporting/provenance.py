"""Where a run's numbers were measured: the machine and the versions of the packages that
compute them.

Every result of a run is a deterministic function of its configuration on one machine and
package set, but not across them: the floating-point kernels torch and numpy pick depend on
the CPU (e.g. whether it has AMX) and on the library versions, and a learner trained by a
different kernel follows a different path. ``results.json`` and ``sweep.json`` therefore
name both (:func:`run_platform`)."""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["PACKAGES", "cpu_model", "platform_line", "run_platform"]

PACKAGES = ("numpy", "torch", "gymnasium", "Box2D", "numba", "scipy", "ray")
"""The packages whose versions a run's numbers depend on."""


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def run_platform() -> dict[str, Any]:
    """The machine (CPU model and count, Python, OS) and the versions of :data:`PACKAGES`
    (``None`` for one not installed)."""
    versions: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": versions,
    }


def platform_line(info: dict[str, Any] | None) -> str:
    """One sentence for a report: where the run was measured (empty for a run made before
    runs recorded it)."""
    if not info:
        return ""
    pk = ", ".join(f"{k} {v}" for k, v in info.get("packages", {}).items() if v)
    return (
        f"Measured on {info.get('cpu_count', '?')} CPUs ({info.get('cpu_model', '?')}), "
        f"Python {info.get('python', '?')}; {pk}. The numbers are reproducible on the same "
        "CPU model and package versions; on others they differ (see the README)."
    )
