"""What each player observes at the end of a round, and the utilities derived from it.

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
"""

from __future__ import annotations

import dataclasses
import math

from components.strategies.params import finite_number, scale_value, sigma_value

__all__ = [
    "REWARD_MAX",
    "REWARD_MIN",
    "WINNERS",
    "ExpertView",
    "LearnerView",
    "expert_utility",
    "learner_utility",
    "normalised_reward",
]

REWARD_MIN = -800.0
"""Lower end of the LunarLander return range used to normalise utilities."""
REWARD_MAX = 320.0
"""Upper end of the LunarLander return range used to normalise utilities."""
WINNERS = ("expert", "learner")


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
        if self.winner is not None and self.winner not in WINNERS:
            raise ValueError(f"winner must be 'expert', 'learner' or None, got {self.winner!r}")
        object.__setattr__(self, "round", int(self.round))
        object.__setattr__(self, "sigma", sigma_value(self.sigma))
        object.__setattr__(
            self, "learner_reward", finite_number(self.learner_reward, "learner_reward")
        )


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
    trusted_agreement: float = math.nan
    """The learner's own check: the share of T_C's steps on which its policy after the
    round takes T_C's action (nan: not measured)."""
    trusted_base: float = math.nan
    """The same share for the policy of T_C alone."""

    def __post_init__(self) -> None:
        if int(self.round) < 0:
            raise ValueError(f"round must be >= 0, got {self.round!r}")
        for name in ("trusted_agreement", "trusted_base"):
            v = float(getattr(self, name))
            if not (math.isnan(v) or 0.0 <= v <= 1.0):
                raise ValueError(f"{name} must be in [0, 1] or nan, got {v!r}")
            object.__setattr__(self, name, v)
        if self.winner not in WINNERS:
            raise ValueError(f"winner must be 'expert' or 'learner', got {self.winner!r}")
        object.__setattr__(self, "round", int(self.round))
        object.__setattr__(self, "o_scale", scale_value(self.o_scale, "o_scale"))
        object.__setattr__(self, "f_scale", scale_value(self.f_scale, "f_scale"))
        object.__setattr__(self, "reward", finite_number(self.reward, "reward"))
        object.__setattr__(
            self, "accepted_fraction", sigma_value(self.accepted_fraction, "accepted_fraction")
        )


def normalised_reward(r: float) -> float:
    return min(1.0, max(0.0, (r - REWARD_MIN) / (REWARD_MAX - REWARD_MIN)))


def expert_utility(view: ExpertView) -> float:
    """The expert's utility in [0, 1]: ``1``/``0`` for a win/loss; in the reward-only
    variant (``winner is None``) ``clip((320 - r) / 1120, 0, 1)``."""
    if view.winner is None:
        return 1.0 - normalised_reward(view.learner_reward)
    return 1.0 if view.winner == "expert" else 0.0


def learner_utility(view: LearnerView, win_weight: float = 0.5) -> float:
    """The learner's utility in [0, 1]:
    ``win_weight * [learner won] + (1 - win_weight) * clip((r + 800) / 1120, 0, 1)``."""
    win = 1.0 if view.winner == "learner" else 0.0
    return win_weight * win + (1.0 - win_weight) * normalised_reward(view.reward)
