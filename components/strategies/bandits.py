"""The bandit algorithms behind the adaptive strategies: EXP3 and regret matching.

Both are shared by the expert's and the learner's versions; K arms.

EXP3 (Auer, Cesa-Bianchi, Freund, Schapire 2002). Log-weights ``L`` start at 0.
The arm is drawn from ``p = (1 - gamma) * softmax(L) + gamma / K``. After playing
arm j with utility u: ``L[j] += eta * u / p[j]`` (importance-weighted utility
estimate); ``eta = gamma / K`` when not given (the original EXP3 rate).

Regret matching with bandit feedback (Hart & Mas-Colell 2000, with exploration).
Cumulative regrets ``R`` start at 0. The regret-matching strategy is
``s = max(R, 0) / sum(max(R, 0))``, uniform when no regret is positive; the arm is
drawn from ``q = (1 - explore) * s + explore / K``. After playing arm j with
utility u, the importance-weighted utility estimate is ``û[j] = u / q[j]``,
``û[i] = 0`` otherwise, its expectation under q is u, and ``R[i] += û[i] - u`` for
every arm i. ``explore = 0`` is pure regret matching, which with bandit feedback
locks onto the first arm that scores; the default ``explore = 0.1`` keeps probing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from components.strategies.params import real_number

__all__ = ["Exp3", "RegretMatching", "arm_index", "sample"]


def sample(rng: np.random.Generator, p: np.ndarray) -> int:
    """Index drawn from the probabilities ``p`` with one ``rng.random()`` call; never
    returns an index of probability 0."""
    cdf = np.cumsum(p)
    u = rng.random() * cdf[-1]
    i = int(np.searchsorted(cdf, u, side="right"))
    return min(i, int(np.flatnonzero(p > 0)[-1]))


def arm_index(values: Sequence[Any], value: Any, what: str) -> int:
    for i, v in enumerate(values):
        if v == value:
            return i
    raise ValueError(f"{what} {value!r} is not an arm of the grid {tuple(values)!r}")


class Exp3:
    """EXP3 over K arms; see the module docstring."""

    def __init__(self, k: int, gamma: Any, eta: Any) -> None:
        g = real_number(gamma, "gamma")
        if not 0.0 < g <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
        if eta is None:
            e = g / k
        else:
            e = real_number(eta, "eta")
            if not 0.0 < e < math.inf:
                raise ValueError(f"eta must be positive and finite, got {eta!r}")
        self.k, self.gamma, self.eta = k, g, e
        self.eta_given = None if eta is None else e
        self.log_w = np.zeros(k)

    def probs(self) -> np.ndarray:
        w = np.exp(self.log_w - self.log_w.max())
        return (1.0 - self.gamma) * w / w.sum() + self.gamma / self.k

    def update(self, arm: int, u: float) -> None:
        p = self.probs()[arm]
        self.log_w[arm] += self.eta * u / p


class RegretMatching:
    """Bandit regret matching with uniform exploration over K arms; see the module docstring."""

    def __init__(self, k: int, explore: Any) -> None:
        x = real_number(explore, "explore")
        if not 0.0 <= x <= 1.0:
            raise ValueError(f"explore must be in [0, 1], got {explore!r}")
        self.k, self.explore = k, x
        self.regrets = np.zeros(k)

    def strategy(self) -> np.ndarray:
        """The regret-matching strategy s (before exploration)."""
        pos = np.maximum(self.regrets, 0.0)
        total = pos.sum()
        return pos / total if total > 0 else np.full(self.k, 1.0 / self.k)

    def probs(self) -> np.ndarray:
        return (1.0 - self.explore) * self.strategy() + self.explore / self.k

    def update(self, arm: int, u: float) -> None:
        q = self.probs()[arm]
        if q <= 0:
            raise ValueError(f"arm {arm} had probability 0 and cannot have been played")
        est = np.zeros(self.k)
        est[arm] = u / q
        self.regrets += est - u
