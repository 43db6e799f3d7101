"""The expert's (adversary's) strategies: how it picks sigma, the fraction it modifies.

Each picks ``choose(rng) -> sigma``:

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
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from components.strategies.bandits import Exp3, RegretMatching, arm_index, sample
from components.strategies.base import ExpertStrategy, check_view
from components.strategies.params import (
    finite_number,
    real_number,
    sigma_grid,
    sigma_value,
    snap,
)
from components.strategies.views import ExpertView, expert_utility, normalised_reward

__all__ = [
    "BEST_RESPONSE_UTILITIES",
    "DEFAULT_SIGMA_GRID",
    "BestResponse",
    "Exp3Sigma",
    "FixedSigma",
    "PaperRule",
    "RandomSigma",
    "RegretMatchingSigma",
]

DEFAULT_SIGMA_GRID: tuple[float, ...] = (0.0, 0.09, 0.27, 0.36, 0.54, 0.81)
"""The sigma values of the paper's Table 1 (0 = clean)."""


class FixedSigma(ExpertStrategy):
    """Always plays ``sigma`` (and ``attack``, when given; None: the run's attack); ignores
    every outcome."""

    name = "fixed"

    def __init__(self, sigma: float, attack: str | None = None) -> None:
        self.sigma = sigma_value(sigma)
        self.attack = None if attack is None else str(attack)

    def config(self) -> dict[str, Any]:
        return {"sigma": self.sigma, **({"attack": self.attack} if self.attack else {})}

    def choose(self, rng: np.random.Generator) -> float:
        return self.sigma

    def move(self, rng: np.random.Generator) -> tuple[float, str | None]:
        return self.sigma, self.attack

    def update(self, view: ExpertView) -> None:
        check_view(view, ExpertView)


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

    def __init__(
        self, start: float = 0.5, step: float = 0.1, lo: float = 0.0, hi: float = 1.0
    ) -> None:
        self.lo, self.hi = sigma_value(lo, "lo"), sigma_value(hi, "hi")
        if self.lo > self.hi:
            raise ValueError(f"lo must be <= hi, got lo={lo!r}, hi={hi!r}")
        self.start = sigma_value(start, "start")
        if not self.lo <= self.start <= self.hi:
            raise ValueError(f"start must be in [lo, hi] = [{lo!r}, {hi!r}], got {start!r}")
        self.step = real_number(step, "step")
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
        check_view(view, ExpertView)
        if view.winner is None:
            ref = self.reference
            won = None if ref is None else view.learner_reward < ref
        else:
            won = view.winner == "expert"
        if won is not None:
            s = self.sigma + self.step if won else self.sigma - self.step
            self.sigma = snap(min(self.hi, max(self.lo, s)))
        self.reward_sum += view.learner_reward
        self.reward_count += 1


class RandomSigma(ExpertStrategy):
    """Each round, a sigma drawn uniformly from ``grid``; ignores every outcome."""

    name = "random"

    def __init__(self, grid: Sequence[float] = DEFAULT_SIGMA_GRID) -> None:
        self.grid = sigma_grid(grid)

    def config(self) -> dict[str, Any]:
        return {"grid": list(self.grid)}

    def probabilities(self) -> np.ndarray:
        return np.full(len(self.grid), 1.0 / len(self.grid))

    def choose(self, rng: np.random.Generator) -> float:
        return self.grid[int(rng.integers(len(self.grid)))]

    def update(self, view: ExpertView) -> None:
        check_view(view, ExpertView)


class Exp3Sigma(ExpertStrategy):
    """EXP3 over the sigma ``grid`` (bandit feedback: only the played arm's utility).

    Play ``p = (1 - gamma) * softmax(L) + gamma / K``; after playing arm j with utility
    ``u = expert_utility(view)`` (win indicator, or ``clip((320 - r) / 1120, 0, 1)`` in
    the reward-only variant): ``L[j] += eta * u / p[j]``; ``eta = gamma / K`` by default.
    ``view.sigma`` must be an arm of the grid.
    """

    name = "exp3"

    def __init__(
        self,
        grid: Sequence[float] = DEFAULT_SIGMA_GRID,
        gamma: float = 0.1,
        eta: float | None = None,
    ) -> None:
        self.grid = sigma_grid(grid)
        self._core = Exp3(len(self.grid), gamma, eta)

    def config(self) -> dict[str, Any]:
        return {"grid": list(self.grid), "gamma": self._core.gamma, "eta": self._core.eta_given}

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round."""
        return self._core.probs()

    def choose(self, rng: np.random.Generator) -> float:
        return self.grid[sample(rng, self._core.probs())]

    def update(self, view: ExpertView) -> None:
        check_view(view, ExpertView)
        self._core.update(arm_index(self.grid, view.sigma, "sigma"), expert_utility(view))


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
        self.grid = sigma_grid(grid)
        self._core = RegretMatching(len(self.grid), explore)

    def config(self) -> dict[str, Any]:
        return {"grid": list(self.grid), "explore": self._core.explore}

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round (exploration included)."""
        return self._core.probs()

    @property
    def regrets(self) -> np.ndarray:
        return self._core.regrets.copy()

    def choose(self, rng: np.random.Generator) -> float:
        return self.grid[sample(rng, self._core.probs())]

    def update(self, view: ExpertView) -> None:
        check_view(view, ExpertView)
        self._core.update(arm_index(self.grid, view.sigma, "sigma"), expert_utility(view))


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

    :meth:`prior` starts it from a measurement instead of uniform play: the reward a
    surrogate learner reached on data modified by each arm (the tournament's expert probes
    plain behaviour cloning on its own pool, see :func:`harness.distributed.actors.probe_arms`).
    """

    name = "best"

    def __init__(
        self,
        grid: Sequence[float] = (0.54, 0.81),
        attacks: Sequence[str] = (),
        gamma: float = 0.2,
        eta: float = 8.0,
        utility: str = _BR_UTILITY,
    ) -> None:
        if utility not in BEST_RESPONSE_UTILITIES:
            raise ValueError(
                f"utility must be one of {', '.join(BEST_RESPONSE_UTILITIES)}, got {utility!r}"
            )
        self.utility = utility
        self.last_utility: float | None = None
        self.grid = sigma_grid(grid)
        self.attacks = tuple(str(a) for a in attacks)
        if len(set(self.attacks)) != len(self.attacks):
            raise ValueError(f"attacks must be distinct, got {list(self.attacks)}")
        self.arms: tuple[tuple[float, str | None], ...] = tuple(
            (s, a) for s in self.grid for a in (self.attacks or (None,))
        )
        self._core = Exp3(len(self.arms), gamma, eta)
        self.utility_sum = 0.0
        self.utility_count = 0

    def config(self) -> dict[str, Any]:
        return {
            "grid": list(self.grid),
            "attacks": list(self.attacks),
            "gamma": self._core.gamma,
            "eta": self._core.eta_given,
            "utility": self.utility,
        }

    def probabilities(self) -> np.ndarray:
        """The mixed strategy of the next round over :attr:`arms`."""
        return self._core.probs()

    def prior(self, rewards: Sequence[float]) -> None:
        """Start from the learner rewards ``rewards[k]`` a surrogate learner reached on data
        modified by arm k: the log-weights become ``eta * (u_k - mean(u))`` with
        ``u_k = clip((320 - r_k) / 1120, 0, 1)``, as if each arm had been credited once
        with its utility over the arms' mean. Only before the first round."""
        if self.utility_count:
            raise ValueError("the prior must be set before the first round")
        r = [finite_number(x, "surrogate reward") for x in rewards]
        if len(r) != len(self.arms):
            raise ValueError(f"need one surrogate reward per arm ({len(self.arms)}), got {len(r)}")
        u = np.array([1.0 - normalised_reward(x) for x in r])
        self._core.log_w = self._core.eta * (u - u.mean())

    def move(self, rng: np.random.Generator) -> tuple[float, str | None]:
        return self.arms[sample(rng, self._core.probs())]

    def choose(self, rng: np.random.Generator) -> float:
        return self.move(rng)[0]

    def update(self, view: ExpertView) -> None:
        check_view(view, ExpertView)
        arm = arm_index(
            self.arms, (view.sigma, view.attack if self.attacks else None), "(sigma, attack)"
        )
        u = 1.0 - normalised_reward(view.learner_reward)
        if self.utility == "marginal":
            ref = u if self.last_utility is None else self.last_utility
        else:
            ref = self.utility_sum / self.utility_count if self.utility_count else u
        self._core.update(arm, u - ref)
        self.utility_sum += u
        self.utility_count += 1
        self.last_utility = u
