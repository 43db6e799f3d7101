"""The meta-game: the exact equilibrium of a zero-sum matrix game, and exploitability.

:func:`solve_zero_sum` solves a matrix game exactly by linear programming (rows:
the learner, maximising; columns: the expert, minimising), and
:func:`exploitability` measures how far a pair of mixed strategies is from an
equilibrium.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np
import scipy.optimize

__all__ = ["Exploitability", "NashResult", "exploitability", "solve_zero_sum"]


@dataclasses.dataclass(frozen=True, eq=False)
class NashResult:
    """An equilibrium of a zero-sum matrix game (read-only arrays)."""

    row_strategy: np.ndarray
    """Mixed strategy of the row player (the learner, maximising)."""
    col_strategy: np.ndarray
    """Mixed strategy of the column player (the expert, minimising)."""
    value: float
    """Value of the game: the row player's guaranteed expected payoff."""


class Exploitability(NamedTuple):
    """How much each player could gain by deviating unilaterally (both >= 0)."""

    row_gain: float
    """``max_i (A q)_i - p A q``: the row player's gain from its best response."""
    col_gain: float
    """``p A q - min_j (p A)_j``: the column player's gain from its best response."""

    @property
    def total(self) -> float:
        """``max(A q) - min(p A)``: the duality gap, 0 exactly at an equilibrium."""
        return self.row_gain + self.col_gain


def _payoff(payoff: Any) -> np.ndarray:
    a = np.array(payoff, dtype=np.float64)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"payoff must be a non-empty 2-D matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("payoff must not contain NaN or infinite entries")
    return a


def _maxmin(a: np.ndarray) -> tuple[np.ndarray, float]:
    """Maxmin strategy of the row player of ``a`` (maximiser) and its value, by LP:
    maximise v subject to ``a^T x >= v``, ``sum(x) = 1``, ``x >= 0``."""
    m, n = a.shape
    c = np.zeros(m + 1)
    c[-1] = -1.0
    a_ub = np.hstack([-a.T, np.ones((n, 1))])
    a_eq = np.ones((1, m + 1))
    a_eq[0, -1] = 0.0
    res = scipy.optimize.linprog(
        c,
        A_ub=a_ub,
        b_ub=np.zeros(n),
        A_eq=a_eq,
        b_eq=[1.0],
        bounds=[(0.0, None)] * m + [(None, None)],
        method="highs",
    )
    if res.status != 0:
        raise RuntimeError(f"linear program failed: {res.message}")
    x = np.clip(res.x[:m], 0.0, None)
    return x / x.sum(), float(res.x[-1])


def solve_zero_sum(payoff: np.ndarray) -> NashResult:
    """Exact equilibrium of the zero-sum game where the row player (the learner) gets
    ``payoff[i, j]`` and maximises it, and the column player (the expert) minimises it.

    The matrix is first shifted and scaled to [-1, 1] (which changes no strategy), then
    each player's maxmin strategy is found by a linear program (``scipy.optimize.linprog``,
    HiGHS). Any finite real matrix works, including 1xN and Nx1; NaN or infinite entries
    raise ``ValueError``.
    """
    a = _payoff(payoff)
    lo, hi = float(a.min()), float(a.max())
    centre, half = (hi + lo) / 2.0, (hi - lo) / 2.0
    if half == 0.0:
        m, n = a.shape
        row, col, value = np.full(m, 1.0 / m), np.full(n, 1.0 / n), lo
    else:
        z = (a - centre) / half
        row, v_row = _maxmin(z)
        col, v_col = _maxmin(-z.T)
        value = centre + half * (v_row - v_col) / 2.0
    row.setflags(write=False)
    col.setflags(write=False)
    return NashResult(row, col, float(value))


def _mixed(x: Any, n: int, name: str) -> np.ndarray:
    p = np.array(x, dtype=np.float64)
    if p.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < -1e-9) or abs(p.sum() - 1.0) > 1e-6:
        raise ValueError(f"{name} must be a probability vector, got {p.tolist()!r}")
    return p


def exploitability(payoff: np.ndarray, row: np.ndarray, col: np.ndarray) -> Exploitability:
    """How much the row player (maximising ``payoff``) and the column player (minimising
    it) could each gain by deviating from the mixed strategies ``row`` and ``col``."""
    a = _payoff(payoff)
    p = _mixed(row, a.shape[0], "row strategy")
    q = _mixed(col, a.shape[1], "col strategy")
    aq, pa = a @ q, p @ a
    v = float(p @ aq)
    return Exploitability(max(0.0, float(aq.max()) - v), max(0.0, v - float(pa.min())))
