"""How reports and README tables write a number and a mean with its interval."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Protocol

__all__ = ["MeanCI", "WithInterval", "fmt", "interval"]


class WithInterval(Protocol):
    """Anything with a mean and its 95% interval (a seed statistic, a row over seeds)."""

    @property
    def mean(self) -> float: ...

    @property
    def ci95(self) -> Sequence[float]: ...


@dataclasses.dataclass(frozen=True)
class MeanCI:
    """A mean and its 95% interval, for a value computed where it is shown."""

    mean: float
    ci95: tuple[float, float]


def fmt(x: float) -> str:
    """One decimal."""
    return f"{x:.1f}"


def interval(row: WithInterval) -> str:
    """``mean [lo, hi]`` of ``row``."""
    lo, hi = row.ci95
    return f"{fmt(row.mean)} [{fmt(lo)}, {fmt(hi)}]"
