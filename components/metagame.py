"""The meta-game: the exact equilibrium of a zero-sum matrix game, and exploitability.

:func:`solve_zero_sum` solves a matrix game exactly by linear programming (rows:
the learner, maximising; columns: the expert, minimising), and
:func:`exploitability` measures how far a pair of mixed strategies is from an
equilibrium.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import scipy.optimize

__all__ = [
    "Exploitability",
    "NashBootstrap",
    "NashResult",
    "bootstrap_nash",
    "exploitability",
    "nash_bootstrap_table",
    "solve_zero_sum",
    "support",
]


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


@dataclasses.dataclass(frozen=True)
class NashBootstrap:
    """How the equilibrium of a meta-game moves when its seeds are resampled."""

    resamples: int
    support_stable: float
    """Fraction of resamples whose equilibrium has the same support (both players) as the
    equilibrium of all seeds."""
    value_ci95: tuple[float, float]
    """2.5 and 97.5 percentiles of the game's value over the resamples."""
    row_in_support: tuple[float, ...]
    """Per row strategy: fraction of resamples in which it has positive probability."""
    col_in_support: tuple[float, ...]
    """Per column strategy: the same."""


def support(result: NashResult, tol: float = 1e-6) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The strategies each player plays with probability above ``tol``."""
    rows = tuple(int(i) for i in np.flatnonzero(result.row_strategy > tol))
    cols = tuple(int(j) for j in np.flatnonzero(result.col_strategy > tol))
    return rows, cols


def bootstrap_nash(
    by_seed: Any, *, n_boot: int = 1000, seed: int = 0, tol: float = 1e-6
) -> NashBootstrap:
    """Resample the seeds of ``by_seed`` (shape (S, rows, cols): one payoff matrix per seed,
    a seed being one replicate) with replacement ``n_boot`` times, solve the game of each
    resample's mean matrix, and report how often the support matches that of all seeds, the
    value's 95% percentile interval and how often each strategy is in the support."""
    a = np.asarray(by_seed, np.float64)
    if a.ndim != 3 or a.shape[0] < 1:
        raise ValueError(f"need one payoff matrix per seed, shape (S, rows, cols), got {a.shape}")
    point = support(solve_zero_sum(a.mean(axis=0)), tol)
    rng = np.random.default_rng(seed)
    same, values = 0, []
    rows_in = np.zeros(a.shape[1])
    cols_in = np.zeros(a.shape[2])
    solved: dict[tuple[int, ...], NashResult] = {}  # a resample is a multiset of seeds
    for _ in range(int(n_boot)):
        pick = tuple(sorted(int(i) for i in rng.integers(0, a.shape[0], a.shape[0])))
        if pick not in solved:
            solved[pick] = solve_zero_sum(a[list(pick)].mean(axis=0))
        res = solved[pick]
        sup = support(res, tol)
        same += sup == point
        values.append(res.value)
        rows_in[list(sup[0])] += 1
        cols_in[list(sup[1])] += 1
    lo, hi = np.percentile(values, [2.5, 97.5])
    n = float(n_boot)
    return NashBootstrap(
        resamples=int(n_boot),
        support_stable=same / n,
        value_ci95=(float(lo), float(hi)),
        row_in_support=tuple(float(x) / n for x in rows_in),
        col_in_support=tuple(float(x) / n for x in cols_in),
    )


def nash_bootstrap_table(
    cells: dict[tuple[str, str], dict[int, float]],
    rows: Sequence[str],
    cols: Sequence[str],
    **kw: Any,
) -> dict[str, Any] | None:
    """:func:`bootstrap_nash` of a tournament's meta-game given per cell (row, column) its
    payoff per seed, over the seeds every cell has, as a JSON-ready record (None for fewer
    than 2 such seeds)."""
    common = [set(v) for v in cells.values()]
    seeds = sorted(set.intersection(*common)) if common else []
    if len(seeds) < 2:
        return None
    by_seed = np.array([[[cells[(r, c)][s] for c in cols] for r in rows] for s in seeds])
    b = bootstrap_nash(by_seed, **kw)
    return {
        "seeds": seeds,
        "resamples": b.resamples,
        "support_stable": b.support_stable,
        "value_ci95": list(b.value_ci95),
        "learner_in_support": dict(zip(rows, b.row_in_support, strict=True)),
        "expert_in_support": dict(zip(cols, b.col_in_support, strict=True)),
    }
