"""The learner's (defence's) strategies: how it picks its threshold scales.

Each picks ``choose(rng) -> (o_scale, f_scale)``:

- :class:`AcceptAll` ("accept-all"): always :data:`ACCEPT_ALL`, the game's no-defence
  baseline (renamed from "no-defence", which in ``lfd-arena sweep`` names plain behaviour
  cloning instead: see :data:`~components.strategies.registry.RENAMED_LEARNER_STRATEGIES`).
- :class:`FixedThresholds` ("fixed"): always the same scales.
- :class:`PaperRuleThresholds` ("paper"): ``scales *= factor`` after a loss
  (tighter), ``scales /= factor`` after a win (looser), clipped to [lo, hi].
- :class:`SelfCheckThresholds` ("self-check"): the paper's rule without the referee's
  bit, the deployable learner: a round counts as lost when its policy's agreement with T_C
  on T_C's own steps fell more than ``tolerance`` below T_C's policy's.
- :class:`HedgeThresholds` ("hedge"): Hedge over a grid of scale pairs; with bandit
  feedback (only the played arm's utility is seen) this is EXP3.
- :class:`RegretMatchingThresholds` ("regret"): bandit regret matching over the grid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from components.strategies.bandits import Exp3, RegretMatching, arm_index, sample
from components.strategies.base import LearnerStrategy, check_view
from components.strategies.params import (
    decode_inf,
    encode_inf,
    real_number,
    scale_value,
    snap,
    threshold_grid,
)
from components.strategies.views import LearnerView, learner_utility

__all__ = [
    "ACCEPT_ALL",
    "DEFAULT_THRESHOLD_GRID",
    "AcceptAll",
    "FixedThresholds",
    "HedgeThresholds",
    "PaperRuleThresholds",
    "RegretMatchingThresholds",
    "SelfCheckThresholds",
]

ACCEPT_ALL: tuple[float, float] = (math.inf, math.inf)
"""The learner move that accepts every partition of every demonstration (no test rejects)."""
DEFAULT_THRESHOLD_GRID: tuple[tuple[float, float], ...] = tuple(
    (s, s) for s in (0.5, 0.75, 1.0, 1.5, 2.0)
)
"""Five arms on the diagonal o_scale == f_scale."""


def _win_weight(w: Any) -> float:
    v = real_number(w, "win_weight")
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"win_weight must be in [0, 1], got {w!r}")
    return v


class AcceptAll(LearnerStrategy):
    """Always :data:`ACCEPT_ALL` = ``(inf, inf)``: Algorithm 1's chained learner (its
    per-partition policies and selector) with infinite thresholds, so it accepts every
    partition of every demonstration: the game's no-defence baseline.

    Not the sweep's ``no-defence`` learner variant, which is plain behaviour cloning on
    every demonstration (no partitions, no selector). Called ``"no-defence"`` before it was
    renamed; the harness maps that name to this one."""

    name = "accept-all"

    def config(self) -> dict[str, Any]:
        return {}

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return ACCEPT_ALL

    def update(self, view: LearnerView) -> None:
        check_view(view, LearnerView)


class FixedThresholds(LearnerStrategy):
    """Always ``(o_scale, f_scale)``; ignores every outcome. A scale may be ``inf`` (or the
    string ``"inf"``): that test then never rejects."""

    name = "fixed"

    def __init__(self, o_scale: float = 1.0, f_scale: float = 1.0) -> None:
        self.o_scale = scale_value(decode_inf(o_scale), "o_scale")
        self.f_scale = scale_value(decode_inf(f_scale), "f_scale")

    def config(self) -> dict[str, Any]:
        return {"o_scale": encode_inf(self.o_scale), "f_scale": encode_inf(self.f_scale)}

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return (self.o_scale, self.f_scale)

    def update(self, view: LearnerView) -> None:
        check_view(view, LearnerView)


class PaperRuleThresholds(LearnerStrategy):
    """The paper's learner rule (Algorithm 1, "update thresholds based on game outcomes").

    Rule: after a loss (the expert won) both ``scales <- max(lo, scale * factor)``
    (tighter); after a win ``scales <- min(hi, scale / factor)`` (looser); both start at
    ``start`` (a number, or an ``(o, f)`` pair) and are rounded to 12 decimals after
    each update. ``0 < factor < 1``.

    The default ``hi`` = 1.0 never loosens past the clean defaults: with a learner that
    re-decides all its data every round, the last round's thresholds decide what the
    final policy learns from. Scales of 2 and more (reached after a few wins with ``hi`` =
    4) let most modified demonstrations in; one step above (``hi`` = 1.25) is enough for a
    best response that keeps attacking at sigma 0.81 to poison every loosened round (the
    rule loosens after each win), and its worst case over the expert strategies on the
    development seeds 60-68 is 218.0 against 228.1 at ``hi`` = 1.0.
    """

    name = "paper"

    def __init__(
        self,
        start: float | tuple[float, float] = 1.0,
        factor: float = 0.8,
        lo: float = 0.25,
        hi: float = 1.0,
    ) -> None:
        self.lo = scale_value(lo, "lo", finite=True)
        self.hi = scale_value(hi, "hi", finite=True)
        if self.lo > self.hi:
            raise ValueError(f"lo must be <= hi, got lo={lo!r}, hi={hi!r}")
        self.factor = real_number(factor, "factor")
        if not 0.0 < self.factor < 1.0:
            raise ValueError(f"factor must be in (0, 1), got {factor!r}")
        pair = (
            start if isinstance(start, Sequence) and not isinstance(start, str) else (start, start)
        )
        if len(pair) != 2:
            raise ValueError(f"start must be a number or an (o, f) pair, got {start!r}")
        self.start = (
            scale_value(pair[0], "start", finite=True),
            scale_value(pair[1], "start", finite=True),
        )
        for s in self.start:
            if not self.lo <= s <= self.hi:
                raise ValueError(f"start must be in [lo, hi] = [{lo!r}, {hi!r}], got {start!r}")
        self.o_scale, self.f_scale = self.start

    def config(self) -> dict[str, Any]:
        start: float | list[float] = (
            self.start[0] if self.start[0] == self.start[1] else list(self.start)
        )
        return {"start": start, "factor": self.factor, "lo": self.lo, "hi": self.hi}

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return (self.o_scale, self.f_scale)

    def _move(self, s: float, won: bool) -> float:
        s = s / self.factor if won else s * self.factor
        return snap(min(self.hi, max(self.lo, s)))

    def update(self, view: LearnerView) -> None:
        check_view(view, LearnerView)
        self._step(view.winner == "learner")

    def _step(self, won: bool) -> None:
        """Both scales one step looser after a win, one step tighter after a loss."""
        self.o_scale = self._move(self.o_scale, won)
        self.f_scale = self._move(self.f_scale, won)


class SelfCheckThresholds(PaperRuleThresholds):
    """The paper's rule on what a deployed learner can see: no referee, no evaluation.

    A deployed learner is never told which demonstrations were modified, so it cannot know
    whether it "won". It can check its own policy against the only data it trusts: after
    each round, the share of T_C's steps on which the round's policy takes T_C's action
    (:attr:`~components.strategies.views.LearnerView.trusted_agreement`) against the same
    share for the policy of T_C alone (``trusted_base``). A round counts as won when
    ``trusted_agreement >= trusted_base - tolerance`` and lost otherwise; the scales then
    move as in :class:`PaperRuleThresholds` (tighter after a loss, looser after a win,
    within [lo, hi]).

    Poison that changes what the policy does where T_C has been lowers the agreement; clean
    data barely does (on the development seed 60 with the game's defaults, three rounds of
    clean demonstrations took it from 0.993 to 0.968, three rounds of the reward-gradient
    attack let in whole to 0.371, state noise to 0.867; ``tolerance`` = 0.05 was set
    there). The check is on T_C's own steps, which T_C's policy was trained on: it is not
    a held-out estimate, and poison that leaves T_C's states alone can pass it.
    """

    name = "self-check"

    def __init__(
        self,
        start: float | tuple[float, float] = 1.0,
        factor: float = 0.8,
        lo: float = 0.25,
        hi: float = 1.0,
        tolerance: float = 0.05,
    ) -> None:
        super().__init__(start, factor, lo, hi)
        self.tolerance = real_number(tolerance, "tolerance")
        if not 0.0 <= self.tolerance <= 1.0:
            raise ValueError(f"tolerance must be in [0, 1], got {tolerance!r}")

    def config(self) -> dict[str, Any]:
        return {**super().config(), "tolerance": self.tolerance}

    def update(self, view: LearnerView) -> None:
        check_view(view, LearnerView)
        if math.isnan(view.trusted_agreement) or math.isnan(view.trusted_base):
            raise ValueError("the self-check strategy needs the learner's own check of T_C")
        self._step(view.trusted_agreement >= view.trusted_base - self.tolerance)


class _GridLearner(LearnerStrategy):
    grid: tuple[tuple[float, float], ...]
    win_weight: float
    _core: Exp3 | RegretMatching

    def _grid_config(self) -> dict[str, Any]:
        return {
            "grid": [[encode_inf(o), encode_inf(f)] for o, f in self.grid],
            "win_weight": self.win_weight,
        }

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round."""
        return self._core.probs()

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return self.grid[sample(rng, self._core.probs())]

    def update(self, view: LearnerView) -> None:
        check_view(view, LearnerView)
        arm = arm_index(self.grid, (view.o_scale, view.f_scale), "(o_scale, f_scale)")
        self._core.update(arm, learner_utility(view, self.win_weight))


def _grid_arg(grid: Any) -> tuple[tuple[float, float], ...]:
    if isinstance(grid, Sequence):
        grid = [
            [decode_inf(x) for x in pair]
            if isinstance(pair, Sequence) and not isinstance(pair, str)
            else pair
            for pair in grid
        ]
    return threshold_grid(grid)


class HedgeThresholds(_GridLearner):
    """Hedge over a grid of ``(o_scale, f_scale)`` arms. With bandit feedback (the learner
    only sees the utility of the arm it played) Hedge becomes EXP3, as implemented here.

    Play ``p = (1 - gamma) * softmax(L) + gamma / K``; after playing arm j with utility
    ``u = learner_utility(view, win_weight)`` = ``win_weight * win + (1 - win_weight) *
    clip((r + 800) / 1120, 0, 1)``: ``L[j] += eta * u / p[j]``; ``eta = gamma / K`` by
    default. The played scales must be an arm of the grid.
    """

    name = "hedge"
    _core: Exp3

    def __init__(
        self,
        grid: Sequence[tuple[float, float]] = DEFAULT_THRESHOLD_GRID,
        gamma: float = 0.1,
        eta: float | None = None,
        win_weight: float = 0.5,
    ) -> None:
        self.grid = _grid_arg(grid)
        self.win_weight = _win_weight(win_weight)
        self._core = Exp3(len(self.grid), gamma, eta)

    def config(self) -> dict[str, Any]:
        return {**self._grid_config(), "gamma": self._core.gamma, "eta": self._core.eta_given}


class RegretMatchingThresholds(_GridLearner):
    """Regret matching over a grid of ``(o_scale, f_scale)`` arms with importance-weighted
    (bandit) utility estimates.

    Play ``q = (1 - explore) * s + explore / K`` where ``s`` is proportional to the
    positive cumulative regrets (uniform when none is positive). After playing arm j
    with utility ``u = learner_utility(view, win_weight)``: ``R[i] += û[i] - u`` with
    ``û[j] = u / q[j]`` and ``û[i] = 0`` for ``i != j``.
    """

    name = "regret"
    _core: RegretMatching

    def __init__(
        self,
        grid: Sequence[tuple[float, float]] = DEFAULT_THRESHOLD_GRID,
        explore: float = 0.1,
        win_weight: float = 0.5,
    ) -> None:
        self.grid = _grid_arg(grid)
        self.win_weight = _win_weight(win_weight)
        self._core = RegretMatching(len(self.grid), explore)

    def config(self) -> dict[str, Any]:
        return {**self._grid_config(), "explore": self._core.explore}

    @property
    def regrets(self) -> np.ndarray:
        return self._core.regrets.copy()
