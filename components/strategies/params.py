"""Validation and strict-JSON encoding of the strategies' parameters."""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "DECIMALS",
    "decode_inf",
    "encode_inf",
    "finite_number",
    "real_number",
    "scale_value",
    "sigma_grid",
    "sigma_value",
    "snap",
    "threshold_grid",
]

DECIMALS = 12
"""The rule-based strategies round their state to this many decimals, so that e.g.
0.5 + 0.1 + 0.1 is exactly 0.7 and a sigma sequence does not drift."""


def real_number(x: Any, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {x!r}") from None
    if math.isnan(v):
        raise ValueError(f"{name} must not be NaN")
    return v


def sigma_value(x: Any, name: str = "sigma") -> float:
    v = real_number(x, name)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {x!r}")
    return v


def scale_value(x: Any, name: str, *, finite: bool = False) -> float:
    v = real_number(x, name)
    if not v > 0.0 or (finite and math.isinf(v)):
        kind = "positive and finite" if finite else "positive"
        raise ValueError(f"{name} must be {kind}, got {x!r}")
    return v


def finite_number(x: Any, name: str) -> float:
    v = real_number(x, name)
    if math.isinf(v):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return v


def sigma_grid(grid: Any) -> tuple[float, ...]:
    try:
        values = tuple(sigma_value(s, "sigma grid value") for s in grid)
    except TypeError:
        raise ValueError(f"sigma grid must be a sequence of numbers, got {grid!r}") from None
    return _distinct_arms(values, "sigma grid", "values")


def threshold_grid(grid: Any) -> tuple[tuple[float, float], ...]:
    arms = []
    try:
        for pair in grid:
            if isinstance(pair, str) or len(pair) != 2:
                raise ValueError(
                    f"threshold grid arms must be (o_scale, f_scale) pairs, got {pair!r}"
                )
            arms.append((scale_value(pair[0], "o_scale"), scale_value(pair[1], "f_scale")))
    except TypeError:
        raise ValueError(f"threshold grid must be a sequence of pairs, got {grid!r}") from None
    return _distinct_arms(tuple(arms), "threshold grid", "arms")


def _distinct_arms(arms: tuple[Any, ...], grid: str, what: str) -> tuple[Any, ...]:
    if not arms:
        raise ValueError(f"{grid} must not be empty")
    if len(set(arms)) != len(arms):
        raise ValueError(f"{grid} {what} must be distinct, got {arms!r}")
    return arms


def encode_inf(x: float) -> float | str:
    """A float as strict JSON: infinity becomes the string ``"inf"``."""
    return "inf" if x == math.inf else float(x)


def decode_inf(x: Any) -> Any:
    """Inverse of :func:`encode_inf`; anything but ``"inf"`` passes through (to be validated)."""
    return math.inf if isinstance(x, str) and x == "inf" else x


def snap(x: float) -> float:
    return round(x, DECIMALS)
