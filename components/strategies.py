"""Strategies of the two players of the demonstration game, and the meta-game solver.

The game (paper, section 3)
    A match is R rounds. In each round:

    1. the **expert** (the adversary) moves first and picks its strength
       ``sigma`` in [0, 1]: the fraction of the demonstrations it modifies;
    2. the **learner** picks its acceptance thresholds. A learner move is a pair of
       positive *scales* ``(o_scale, f_scale)``; the thresholds actually used are
       ``o_thr = o_scale * o_default`` and ``f_thr = f_scale * f_default``, where the
       defaults are computed from clean data elsewhere. Smaller scales are stricter.
       The special move :data:`ACCEPT_ALL` ``= (inf, inf)`` accepts everything (the
       learner without a defence);
    3. the referee declares the expert the winner when the learner accepted a strict
       majority of the modified demonstrations, the learner otherwise;
    4. evaluators measure the learner's mean reward (LunarLander returns, roughly
       ``REWARD_MIN = -800`` .. ``REWARD_MAX = 320``);
    5. both players observe the outcome: the expert through an :class:`ExpertView`,
       the learner through a :class:`LearnerView`. In the *reward-only* variant
       (paper, section 5) the expert is not told who won (``ExpertView.winner is
       None``) and sees only the learner's mean reward.

Utilities (used by the adaptive strategies; both in [0, 1], higher is better)
    - expert, full information: ``1`` if the expert won, ``0`` if it lost;
    - expert, reward-only: ``clip((REWARD_MAX - r) / (REWARD_MAX - REWARD_MIN), 0, 1)``
      = ``clip((320 - r) / 1120, 0, 1)``, a decreasing function of the learner's reward r;
    - learner: ``w * [learner won] + (1 - w) * clip((r - REWARD_MIN) / 1120, 0, 1)``
      = ``w * win + (1 - w) * clip((r + 800) / 1120, 0, 1)`` with ``win_weight`` w = 0.5
      by default.

    See :func:`expert_utility` and :func:`learner_utility`.

Expert strategies (``choose(rng) -> sigma``)
    - :class:`FixedSigma` ("fixed"): always the same sigma.
    - :class:`PaperRule` ("paper"): ``sigma += step`` after a win (bolder), ``sigma -=
      step`` after a loss (stealthier), clipped to [lo, hi]. In the reward-only variant
      a round counts as a win when the learner's reward is strictly below the mean of
      all the learner rewards observed in the earlier rounds; the first round gives no
      reference and leaves sigma unchanged.
    - :class:`RandomSigma` ("random"): uniform over a sigma grid.
    - :class:`Exp3Sigma` ("exp3"): EXP3 over a sigma grid.
    - :class:`RegretMatchingSigma` ("regret"): bandit regret matching over a sigma grid.
    - :class:`BestResponse` ("best"): EXP3 over (sigma, attack) arms on the reward-only
      utility, to minimise the learner's reward.
    - ``fixed:SIGMA``: a :class:`FixedSigma` of that sigma.

Learner strategies (``choose(rng) -> (o_scale, f_scale)``)
    - :class:`NoDefence` ("no-defence"): always :data:`ACCEPT_ALL`.
    - :class:`FixedThresholds` ("fixed"): always the same scales.
    - :class:`PaperRuleThresholds` ("paper"): ``scales *= factor`` after a loss
      (tighter), ``scales /= factor`` after a win (looser), clipped to [lo, hi].
    - :class:`HedgeThresholds` ("hedge"): Hedge over a grid of scale pairs; with bandit
      feedback (only the played arm's utility is seen) this is EXP3.
    - :class:`RegretMatchingThresholds` ("regret"): bandit regret matching over the grid.

Bandit algorithms (shared by the expert's and the learner's versions; K arms)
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

Meta-game
    :func:`solve_zero_sum` solves a matrix game exactly by linear programming (rows:
    the learner, maximising; columns: the expert, minimising), and
    :func:`exploitability` measures how far a pair of mixed strategies is from an
    equilibrium.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np
import scipy.optimize

__all__ = [
    "ACCEPT_ALL",
    "DEFAULT_SIGMA_GRID",
    "DEFAULT_THRESHOLD_GRID",
    "EXPERT_STRATEGIES",
    "LEARNER_STRATEGIES",
    "REWARD_MAX",
    "REWARD_MIN",
    "BestResponse",
    "Exp3Sigma",
    "ExpertStrategy",
    "ExpertView",
    "Exploitability",
    "FixedSigma",
    "FixedThresholds",
    "HedgeThresholds",
    "LearnerStrategy",
    "LearnerView",
    "NashResult",
    "NoDefence",
    "PaperRule",
    "PaperRuleThresholds",
    "RandomSigma",
    "RegretMatchingSigma",
    "RegretMatchingThresholds",
    "check_expert_strategy",
    "expert_utility",
    "exploitability",
    "fixed_sigma_of",
    "learner_utility",
    "make_expert_strategy",
    "make_learner_strategy",
    "solve_zero_sum",
]

REWARD_MIN = -800.0
"""Lower end of the LunarLander return range used to normalise utilities."""
REWARD_MAX = 320.0
"""Upper end of the LunarLander return range used to normalise utilities."""
ACCEPT_ALL: tuple[float, float] = (math.inf, math.inf)
"""The learner move that accepts every demonstration (no defence)."""
DEFAULT_SIGMA_GRID: tuple[float, ...] = (0.0, 0.09, 0.27, 0.36, 0.54, 0.81)
"""The sigma values of the paper's Table 1 (0 = clean)."""
DEFAULT_THRESHOLD_GRID: tuple[tuple[float, float], ...] = tuple(
    (s, s) for s in (0.5, 0.75, 1.0, 1.5, 2.0)
)
"""Five arms on the diagonal o_scale == f_scale."""

_WINNERS = ("expert", "learner")
_DECIMALS = 12
"""The rule-based strategies round their state to this many decimals, so that e.g.
0.5 + 0.1 + 0.1 is exactly 0.7 and a sigma sequence does not drift."""


# ---------------------------------------------------------------------------------------
# validation and encoding helpers


def _real(x: Any, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {x!r}") from None
    if math.isnan(v):
        raise ValueError(f"{name} must not be NaN")
    return v


def _sigma(x: Any, name: str = "sigma") -> float:
    v = _real(x, name)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {x!r}")
    return v


def _scale(x: Any, name: str, *, finite: bool = False) -> float:
    v = _real(x, name)
    if not v > 0.0 or (finite and math.isinf(v)):
        kind = "positive and finite" if finite else "positive"
        raise ValueError(f"{name} must be {kind}, got {x!r}")
    return v


def _finite(x: Any, name: str) -> float:
    v = _real(x, name)
    if math.isinf(v):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return v


def _sigma_grid(grid: Any) -> tuple[float, ...]:
    try:
        values = tuple(_sigma(s, "sigma grid value") for s in grid)
    except TypeError:
        raise ValueError(f"sigma grid must be a sequence of numbers, got {grid!r}") from None
    if not values:
        raise ValueError("sigma grid must not be empty")
    if len(set(values)) != len(values):
        raise ValueError(f"sigma grid values must be distinct, got {values!r}")
    return values


def _threshold_grid(grid: Any) -> tuple[tuple[float, float], ...]:
    arms = []
    try:
        for pair in grid:
            if isinstance(pair, str) or len(pair) != 2:
                raise ValueError(f"threshold grid arms must be (o_scale, f_scale) pairs, got {pair!r}")
            arms.append((_scale(pair[0], "o_scale"), _scale(pair[1], "f_scale")))
    except TypeError:
        raise ValueError(f"threshold grid must be a sequence of pairs, got {grid!r}") from None
    if not arms:
        raise ValueError("threshold grid must not be empty")
    if len(set(arms)) != len(arms):
        raise ValueError(f"threshold grid arms must be distinct, got {tuple(arms)!r}")
    return tuple(arms)


def _enc(x: float) -> float | str:
    """A float as strict JSON: infinity becomes the string ``"inf"``."""
    return "inf" if x == math.inf else float(x)


def _dec(x: Any) -> Any:
    """Inverse of :func:`_enc`; anything but ``"inf"`` passes through (to be validated)."""
    return math.inf if isinstance(x, str) and x == "inf" else x


def _snap(x: float) -> float:
    return round(x, _DECIMALS)


def _sample(rng: np.random.Generator, p: np.ndarray) -> int:
    """Index drawn from the probabilities ``p`` with one ``rng.random()`` call; never
    returns an index of probability 0."""
    cdf = np.cumsum(p)
    u = rng.random() * cdf[-1]
    i = int(np.searchsorted(cdf, u, side="right"))
    return min(i, int(np.flatnonzero(p > 0)[-1]))


def _arm_index(values: Sequence[Any], value: Any, what: str) -> int:
    for i, v in enumerate(values):
        if v == value:
            return i
    raise ValueError(f"{what} {value!r} is not an arm of the grid {tuple(values)!r}")


# ---------------------------------------------------------------------------------------
# observations and utilities


@dataclasses.dataclass(frozen=True)
class ExpertView:
    """What the expert observes at the end of a round."""

    round: int
    sigma: float
    """The sigma the expert played."""
    winner: str | None
    """``"expert"`` or ``"learner"``; ``None`` in the reward-only variant."""
    learner_reward: float
    """The learner's mean evaluation reward after the round."""
    attack: str | None = None
    """The modification strategy the expert played, when its move chose one."""

    def __post_init__(self) -> None:
        if int(self.round) < 0:
            raise ValueError(f"round must be >= 0, got {self.round!r}")
        if self.winner is not None and self.winner not in _WINNERS:
            raise ValueError(f"winner must be 'expert', 'learner' or None, got {self.winner!r}")
        object.__setattr__(self, "round", int(self.round))
        object.__setattr__(self, "sigma", _sigma(self.sigma))
        object.__setattr__(self, "learner_reward", _finite(self.learner_reward, "learner_reward"))


@dataclasses.dataclass(frozen=True)
class LearnerView:
    """What the learner observes at the end of a round."""

    round: int
    o_scale: float
    f_scale: float
    """The scales the learner played (``inf`` for accept everything)."""
    winner: str
    """``"expert"`` or ``"learner"``."""
    reward: float
    """The learner's mean evaluation reward after the round."""
    accepted_fraction: float
    """Fraction of the demonstrations (or partitions) the learner accepted, in [0, 1]."""

    def __post_init__(self) -> None:
        if int(self.round) < 0:
            raise ValueError(f"round must be >= 0, got {self.round!r}")
        if self.winner not in _WINNERS:
            raise ValueError(f"winner must be 'expert' or 'learner', got {self.winner!r}")
        object.__setattr__(self, "round", int(self.round))
        object.__setattr__(self, "o_scale", _scale(self.o_scale, "o_scale"))
        object.__setattr__(self, "f_scale", _scale(self.f_scale, "f_scale"))
        object.__setattr__(self, "reward", _finite(self.reward, "reward"))
        object.__setattr__(
            self, "accepted_fraction", _sigma(self.accepted_fraction, "accepted_fraction")
        )


def _normalised_reward(r: float) -> float:
    return min(1.0, max(0.0, (r - REWARD_MIN) / (REWARD_MAX - REWARD_MIN)))


def expert_utility(view: ExpertView) -> float:
    """The expert's utility in [0, 1]: ``1``/``0`` for a win/loss; in the reward-only
    variant (``winner is None``) ``clip((320 - r) / 1120, 0, 1)``."""
    if view.winner is None:
        return 1.0 - _normalised_reward(view.learner_reward)
    return 1.0 if view.winner == "expert" else 0.0


def learner_utility(view: LearnerView, win_weight: float = 0.5) -> float:
    """The learner's utility in [0, 1]:
    ``win_weight * [learner won] + (1 - win_weight) * clip((r + 800) / 1120, 0, 1)``."""
    win = 1.0 if view.winner == "learner" else 0.0
    return win_weight * win + (1.0 - win_weight) * _normalised_reward(view.reward)


# ---------------------------------------------------------------------------------------
# bandit cores


class _Exp3:
    """EXP3 over K arms; see the module docstring."""

    def __init__(self, k: int, gamma: Any, eta: Any) -> None:
        g = _real(gamma, "gamma")
        if not 0.0 < g <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
        if eta is None:
            e = g / k
        else:
            e = _real(eta, "eta")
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



class _RegretMatching:
    """Bandit regret matching with uniform exploration over K arms; see the module docstring."""

    def __init__(self, k: int, explore: Any) -> None:
        x = _real(explore, "explore")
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


# ---------------------------------------------------------------------------------------
# common base


class _Strategy(abc.ABC):
    name: ClassVar[str]

    @abc.abstractmethod
    def config(self) -> dict[str, Any]:
        """Constructor keyword arguments, JSON-serialisable: ``make_*_strategy(self.name,
        **self.config())`` builds an equivalent fresh strategy."""

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.config().items())
        return f"{type(self).__name__}({args})"


class ExpertStrategy(_Strategy):
    """An expert (adversary) strategy: picks sigma in [0, 1] each round."""

    @abc.abstractmethod
    def choose(self, rng: np.random.Generator) -> float:
        """The sigma for the next round, in [0, 1]."""

    def move(self, rng: np.random.Generator) -> tuple[float, str | None]:
        """The next round's move: (sigma, attack), attack None for the run's own attack.
        Only a strategy that searches over attacks (:class:`BestResponse`) names one."""
        return self.choose(rng), None

    @abc.abstractmethod
    def update(self, view: ExpertView) -> None:
        """Learn from the outcome of the round just played."""


class LearnerStrategy(_Strategy):
    """A learner (defence) strategy: picks threshold scales ``(o_scale, f_scale)``."""

    @abc.abstractmethod
    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        """The scales for the next round (``ACCEPT_ALL`` to accept everything)."""

    @abc.abstractmethod
    def update(self, view: LearnerView) -> None:
        """Learn from the outcome of the round just played."""


def _check_view(view: Any, cls: type) -> None:
    if not isinstance(view, cls):
        raise TypeError(f"expected a {cls.__name__}, got {type(view).__name__}")


# ---------------------------------------------------------------------------------------
# expert strategies


class FixedSigma(ExpertStrategy):
    """Always plays ``sigma``; ignores every outcome."""

    name = "fixed"

    def __init__(self, sigma: float) -> None:
        self.sigma = _sigma(sigma)

    def config(self) -> dict[str, Any]:
        return {"sigma": self.sigma}

    def choose(self, rng: np.random.Generator) -> float:
        return self.sigma

    def update(self, view: ExpertView) -> None:
        _check_view(view, ExpertView)


class PaperRule(ExpertStrategy):
    """The paper's expert rule (Algorithm 2, "update sigma based on game outcomes").

    Rule: after a win ``sigma <- min(hi, sigma + step)`` (bolder); after a loss
    ``sigma <- max(lo, sigma - step)`` (stealthier); sigma starts at ``start`` and is
    rounded to 12 decimals after each update.

    Reward-only variant (``view.winner is None``): the round is inferred a win when the
    learner's reward is strictly below the reference, the mean of the learner rewards of
    all earlier views (of either variant); the first view has no reference and leaves
    sigma unchanged. Every view's reward then joins the reference.
    """

    name = "paper"

    def __init__(self, start: float = 0.5, step: float = 0.1, lo: float = 0.0,
                 hi: float = 1.0) -> None:
        self.lo, self.hi = _sigma(lo, "lo"), _sigma(hi, "hi")
        if self.lo > self.hi:
            raise ValueError(f"lo must be <= hi, got lo={lo!r}, hi={hi!r}")
        self.start = _sigma(start, "start")
        if not self.lo <= self.start <= self.hi:
            raise ValueError(f"start must be in [lo, hi] = [{lo!r}, {hi!r}], got {start!r}")
        self.step = _real(step, "step")
        if not 0.0 < self.step <= 1.0:
            raise ValueError(f"step must be in (0, 1], got {step!r}")
        self.sigma = self.start
        self.reward_sum = 0.0
        self.reward_count = 0

    def config(self) -> dict[str, Any]:
        return {"start": self.start, "step": self.step, "lo": self.lo, "hi": self.hi}

    @property
    def reference(self) -> float | None:
        """Mean learner reward observed so far (``None`` before the first view)."""
        return self.reward_sum / self.reward_count if self.reward_count else None

    def choose(self, rng: np.random.Generator) -> float:
        return self.sigma

    def update(self, view: ExpertView) -> None:
        _check_view(view, ExpertView)
        if view.winner is None:
            ref = self.reference
            won = None if ref is None else view.learner_reward < ref
        else:
            won = view.winner == "expert"
        if won is not None:
            s = self.sigma + self.step if won else self.sigma - self.step
            self.sigma = _snap(min(self.hi, max(self.lo, s)))
        self.reward_sum += view.learner_reward
        self.reward_count += 1



class RandomSigma(ExpertStrategy):
    """Each round, a sigma drawn uniformly from ``grid``; ignores every outcome."""

    name = "random"

    def __init__(self, grid: Sequence[float] = DEFAULT_SIGMA_GRID) -> None:
        self.grid = _sigma_grid(grid)

    def config(self) -> dict[str, Any]:
        return {"grid": list(self.grid)}

    def probabilities(self) -> np.ndarray:
        return np.full(len(self.grid), 1.0 / len(self.grid))

    def choose(self, rng: np.random.Generator) -> float:
        return self.grid[int(rng.integers(len(self.grid)))]

    def update(self, view: ExpertView) -> None:
        _check_view(view, ExpertView)


class Exp3Sigma(ExpertStrategy):
    """EXP3 over the sigma ``grid`` (bandit feedback: only the played arm's utility).

    Play ``p = (1 - gamma) * softmax(L) + gamma / K``; after playing arm j with utility
    ``u = expert_utility(view)`` (win indicator, or ``clip((320 - r) / 1120, 0, 1)`` in
    the reward-only variant): ``L[j] += eta * u / p[j]``; ``eta = gamma / K`` by default.
    ``view.sigma`` must be an arm of the grid.
    """

    name = "exp3"

    def __init__(self, grid: Sequence[float] = DEFAULT_SIGMA_GRID, gamma: float = 0.1,
                 eta: float | None = None) -> None:
        self.grid = _sigma_grid(grid)
        self._core = _Exp3(len(self.grid), gamma, eta)

    def config(self) -> dict[str, Any]:
        return {"grid": list(self.grid), "gamma": self._core.gamma, "eta": self._core.eta_given}

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round."""
        return self._core.probs()

    def choose(self, rng: np.random.Generator) -> float:
        return self.grid[_sample(rng, self._core.probs())]

    def update(self, view: ExpertView) -> None:
        _check_view(view, ExpertView)
        self._core.update(_arm_index(self.grid, view.sigma, "sigma"), expert_utility(view))



class RegretMatchingSigma(ExpertStrategy):
    """Regret matching over the sigma ``grid`` with importance-weighted (bandit) utility
    estimates.

    Play ``q = (1 - explore) * s + explore / K`` where ``s`` is proportional to the
    positive cumulative regrets (uniform when none is positive). After playing arm j
    with utility ``u = expert_utility(view)``: ``R[i] += û[i] - u`` with ``û[j] = u /
    q[j]`` and ``û[i] = 0`` for ``i != j``. ``view.sigma`` must be an arm of the grid.
    """

    name = "regret"

    def __init__(self, grid: Sequence[float] = DEFAULT_SIGMA_GRID, explore: float = 0.1) -> None:
        self.grid = _sigma_grid(grid)
        self._core = _RegretMatching(len(self.grid), explore)

    def config(self) -> dict[str, Any]:
        return {"grid": list(self.grid), "explore": self._core.explore}

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round (exploration included)."""
        return self._core.probs()

    @property
    def regrets(self) -> np.ndarray:
        return self._core.regrets.copy()

    def choose(self, rng: np.random.Generator) -> float:
        return self.grid[_sample(rng, self._core.probs())]

    def update(self, view: ExpertView) -> None:
        _check_view(view, ExpertView)
        self._core.update(_arm_index(self.grid, view.sigma, "sigma"), expert_utility(view))



BEST_RESPONSE_UTILITIES = ("level", "marginal")
"""How :class:`BestResponse` credits an arm: ``level`` = the round's utility minus the mean
of all utilities so far; ``marginal`` = the round's utility minus the previous round's
(the change in the learner's reward the move caused)."""
_BR_UTILITY = "marginal"


class BestResponse(ExpertStrategy):
    """An expert that searches its moves to minimise the learner's reward: EXP3 over the
    arms (sigma, attack) of ``grid`` x ``attacks``, on the reward-only utility
    ``clip((320 - r) / 1120, 0, 1)`` whatever the run tells it about the winner (it tries
    to hurt the learner, not to win the referee's count).

    The learner carries its data from round to round, so the level of its reward is the
    work of every earlier move; by default (``utility="marginal"``) an arm is credited with
    the change of the utility since the previous round, i.e. the drop in the learner's
    reward its move caused (``"level"``: the utility minus the mean of all utilities so
    far). The first round has no reference and moves nothing. To learn within the few
    rounds of a match the learning rate is large (``eta`` = 8 by default): an arm that
    hurts gains weight fast, one after which the learner recovers loses it. Every arm
    keeps at least ``gamma / K`` probability. ``attacks`` empty: the run's attack only
    (the move names none).
    """

    name = "best"

    def __init__(self, grid: Sequence[float] = (0.54, 0.81),
                 attacks: Sequence[str] = (), gamma: float = 0.2, eta: float = 8.0,
                 utility: str = _BR_UTILITY) -> None:
        if utility not in BEST_RESPONSE_UTILITIES:
            raise ValueError(f"utility must be one of {', '.join(BEST_RESPONSE_UTILITIES)}, "
                             f"got {utility!r}")
        self.utility = utility
        self.last_utility: float | None = None
        self.grid = _sigma_grid(grid)
        self.attacks = tuple(str(a) for a in attacks)
        if len(set(self.attacks)) != len(self.attacks):
            raise ValueError(f"attacks must be distinct, got {list(self.attacks)}")
        self.arms: tuple[tuple[float, str | None], ...] = tuple(
            (s, a) for s in self.grid for a in (self.attacks or (None,)))
        self._core = _Exp3(len(self.arms), gamma, eta)
        self.utility_sum = 0.0
        self.utility_count = 0

    def config(self) -> dict[str, Any]:
        return {"grid": list(self.grid), "attacks": list(self.attacks), "gamma": self._core.gamma,
                "eta": self._core.eta_given, "utility": self.utility}

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round over :attr:`arms`."""
        return self._core.probs()

    def move(self, rng: np.random.Generator) -> tuple[float, str | None]:
        return self.arms[_sample(rng, self._core.probs())]

    def choose(self, rng: np.random.Generator) -> float:
        return self.move(rng)[0]

    def update(self, view: ExpertView) -> None:
        _check_view(view, ExpertView)
        arm = _arm_index(self.arms, (view.sigma, view.attack if self.attacks else None),
                         "(sigma, attack)")
        u = 1.0 - _normalised_reward(view.learner_reward)
        if self.utility == "marginal":
            ref = u if self.last_utility is None else self.last_utility
        else:
            ref = self.utility_sum / self.utility_count if self.utility_count else u
        self._core.update(arm, u - ref)
        self.utility_sum += u
        self.utility_count += 1
        self.last_utility = u



# ---------------------------------------------------------------------------------------
# learner strategies


def _win_weight(w: Any) -> float:
    v = _real(w, "win_weight")
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"win_weight must be in [0, 1], got {w!r}")
    return v


class NoDefence(LearnerStrategy):
    """Always :data:`ACCEPT_ALL` = ``(inf, inf)``: accepts every demonstration."""

    name = "no-defence"

    def config(self) -> dict[str, Any]:
        return {}

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return ACCEPT_ALL

    def update(self, view: LearnerView) -> None:
        _check_view(view, LearnerView)


class FixedThresholds(LearnerStrategy):
    """Always ``(o_scale, f_scale)``; ignores every outcome. A scale may be ``inf`` (or the
    string ``"inf"``): that test then never rejects."""

    name = "fixed"

    def __init__(self, o_scale: float = 1.0, f_scale: float = 1.0) -> None:
        self.o_scale = _scale(_dec(o_scale), "o_scale")
        self.f_scale = _scale(_dec(f_scale), "f_scale")

    def config(self) -> dict[str, Any]:
        return {"o_scale": _enc(self.o_scale), "f_scale": _enc(self.f_scale)}

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return (self.o_scale, self.f_scale)

    def update(self, view: LearnerView) -> None:
        _check_view(view, LearnerView)


class PaperRuleThresholds(LearnerStrategy):
    """The paper's learner rule (Algorithm 1, "update thresholds based on game outcomes").

    Rule: after a loss (the expert won) both ``scales <- max(lo, scale * factor)``
    (tighter); after a win ``scales <- min(hi, scale / factor)`` (looser); both start at
    ``start`` (a number, or an ``(o, f)`` pair) and are rounded to 12 decimals after
    each update. ``0 < factor < 1``.

    The default ``hi`` = 1.25 allows one step above the clean defaults: with a learner
    that re-decides all its data every round, the last round's thresholds decide what
    the final policy learns from, and scales of 2 and more (reached after a few wins with
    ``hi`` = 4) let most modified demonstrations in (measured on development seeds).
    """

    name = "paper"

    def __init__(self, start: float | tuple[float, float] = 1.0, factor: float = 0.8,
                 lo: float = 0.25, hi: float = 1.25) -> None:
        self.lo = _scale(lo, "lo", finite=True)
        self.hi = _scale(hi, "hi", finite=True)
        if self.lo > self.hi:
            raise ValueError(f"lo must be <= hi, got lo={lo!r}, hi={hi!r}")
        self.factor = _real(factor, "factor")
        if not 0.0 < self.factor < 1.0:
            raise ValueError(f"factor must be in (0, 1), got {factor!r}")
        pair = start if isinstance(start, Sequence) and not isinstance(start, str) else (start, start)
        if len(pair) != 2:
            raise ValueError(f"start must be a number or an (o, f) pair, got {start!r}")
        self.start = (_scale(pair[0], "start", finite=True), _scale(pair[1], "start", finite=True))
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
        return _snap(min(self.hi, max(self.lo, s)))

    def update(self, view: LearnerView) -> None:
        _check_view(view, LearnerView)
        won = view.winner == "learner"
        self.o_scale = self._move(self.o_scale, won)
        self.f_scale = self._move(self.f_scale, won)



class _GridLearner(LearnerStrategy):
    grid: tuple[tuple[float, float], ...]
    win_weight: float
    _core: _Exp3 | _RegretMatching

    def _grid_config(self) -> dict[str, Any]:
        return {"grid": [[_enc(o), _enc(f)] for o, f in self.grid], "win_weight": self.win_weight}

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round."""
        return self._core.probs()

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return self.grid[_sample(rng, self._core.probs())]

    def update(self, view: LearnerView) -> None:
        _check_view(view, LearnerView)
        arm = _arm_index(self.grid, (view.o_scale, view.f_scale), "(o_scale, f_scale)")
        self._core.update(arm, learner_utility(view, self.win_weight))



def _grid_arg(grid: Any) -> tuple[tuple[float, float], ...]:
    if isinstance(grid, Sequence):
        grid = [[_dec(x) for x in pair] if isinstance(pair, Sequence) and not isinstance(pair, str)
                else pair for pair in grid]
    return _threshold_grid(grid)


class HedgeThresholds(_GridLearner):
    """Hedge over a grid of ``(o_scale, f_scale)`` arms. With bandit feedback (the learner
    only sees the utility of the arm it played) Hedge becomes EXP3, as implemented here.

    Play ``p = (1 - gamma) * softmax(L) + gamma / K``; after playing arm j with utility
    ``u = learner_utility(view, win_weight)`` = ``win_weight * win + (1 - win_weight) *
    clip((r + 800) / 1120, 0, 1)``: ``L[j] += eta * u / p[j]``; ``eta = gamma / K`` by
    default. The played scales must be an arm of the grid.
    """

    name = "hedge"

    def __init__(self, grid: Sequence[tuple[float, float]] = DEFAULT_THRESHOLD_GRID,
                 gamma: float = 0.1, eta: float | None = None, win_weight: float = 0.5) -> None:
        self.grid = _grid_arg(grid)
        self.win_weight = _win_weight(win_weight)
        self._core = _Exp3(len(self.grid), gamma, eta)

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

    def __init__(self, grid: Sequence[tuple[float, float]] = DEFAULT_THRESHOLD_GRID,
                 explore: float = 0.1, win_weight: float = 0.5) -> None:
        self.grid = _grid_arg(grid)
        self.win_weight = _win_weight(win_weight)
        self._core = _RegretMatching(len(self.grid), explore)

    def config(self) -> dict[str, Any]:
        return {**self._grid_config(), "explore": self._core.explore}

    @property
    def regrets(self) -> np.ndarray:
        return self._core.regrets.copy()


# ---------------------------------------------------------------------------------------
# registries

EXPERT_STRATEGIES: dict[str, Callable[..., ExpertStrategy]] = {
    "fixed": FixedSigma,
    "paper": PaperRule,
    "random": RandomSigma,
    "exp3": Exp3Sigma,
    "regret": RegretMatchingSigma,
    "best": BestResponse,
}
"""Expert strategy constructors by name. ``fixed:SIGMA`` (e.g. ``fixed:0.54``) names a
fixed expert of that sigma (:func:`make_expert_strategy`)."""

LEARNER_STRATEGIES: dict[str, Callable[..., LearnerStrategy]] = {
    "no-defence": NoDefence,
    "fixed": FixedThresholds,
    "paper": PaperRuleThresholds,
    "hedge": HedgeThresholds,
    "regret": RegretMatchingThresholds,
}
"""Learner strategy constructors by name (they accept the JSON ``config()`` forms,
e.g. ``"inf"`` for an infinite scale)."""


def _make(registry: dict[str, Callable[..., Any]], kind: str, name: str, kw: dict[str, Any]) -> Any:
    if name not in registry:
        raise ValueError(f"unknown {kind} strategy {name!r}; choose from {', '.join(registry)}")
    try:
        return registry[name](**kw)
    except TypeError as exc:
        raise ValueError(f"bad arguments for {kind} strategy {name!r}: {exc}") from None


def fixed_sigma_of(name: str) -> float | None:
    """The sigma of an expert named ``fixed:SIGMA``; None for any other name. A malformed
    sigma is a ValueError."""
    if not name.startswith("fixed:"):
        return None
    text = name[len("fixed:"):]
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expert strategy {name!r}: {text!r} is not a sigma") from None
    return _sigma(value)


def check_expert_strategy(name: str) -> None:
    """Raise a one-line ValueError unless ``name`` is a known expert strategy."""
    if fixed_sigma_of(name) is None and name not in EXPERT_STRATEGIES:
        raise ValueError(f"unknown expert strategy {name!r}; choose from "
                         f"{', '.join(EXPERT_STRATEGIES)} or fixed:SIGMA")


def make_expert_strategy(name: str, **kw: Any) -> ExpertStrategy:
    """Build the expert strategy registered as ``name`` with keyword arguments ``kw``
    (``fixed:SIGMA``: a :class:`FixedSigma` of that sigma)."""
    sigma = fixed_sigma_of(name)
    if sigma is not None:
        return FixedSigma(sigma)
    return _make(EXPERT_STRATEGIES, "expert", name, kw)


def make_learner_strategy(name: str, **kw: Any) -> LearnerStrategy:
    """Build the learner strategy registered as ``name`` with keyword arguments ``kw``."""
    return _make(LEARNER_STRATEGIES, "learner", name, kw)


# ---------------------------------------------------------------------------------------
# meta-game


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
        c, A_ub=a_ub, b_ub=np.zeros(n), A_eq=a_eq, b_eq=[1.0],
        bounds=[(0.0, None)] * m + [(None, None)], method="highs",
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
