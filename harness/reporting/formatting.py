"""How reports and README tables write a number and a mean with its interval."""

from __future__ import annotations

from typing import Any

__all__ = ["fmt", "interval"]


def fmt(x: float) -> str:
    """One decimal."""
    return f"{x:.1f}"


def interval(row: dict[str, Any]) -> str:
    """``mean [lo, hi]`` of a row with ``mean`` and ``ci95``."""
    lo, hi = row["ci95"]
    return f"{fmt(row['mean'])} [{fmt(lo)}, {fmt(hi)}]"
