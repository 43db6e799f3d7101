"""Figures of the reports: matplotlib on the Agg backend, saved as PNG atomically."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from recordings import write_atomic

__all__ = ["pyplot", "save_png"]


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (imported on first use: it is heavy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig, path: Path) -> None:
    """A figure as PNG, written atomically (never a half-written file, also on a full disk)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    write_atomic(path, buf.getvalue())
