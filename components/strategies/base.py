"""The interfaces of the two players' strategies."""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

from components.strategies.views import ExpertView, LearnerView

__all__ = ["ExpertStrategy", "LearnerStrategy", "Strategy", "check_view"]


class Strategy(abc.ABC):
    name: ClassVar[str]

    @abc.abstractmethod
    def config(self) -> dict[str, Any]:
        """Constructor keyword arguments, JSON-serialisable: ``make_*_strategy(self.name,
        **self.config())`` builds an equivalent fresh strategy."""

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.config().items())
        return f"{type(self).__name__}({args})"


class ExpertStrategy(Strategy):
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


class LearnerStrategy(Strategy):
    """A learner (defence) strategy: picks threshold scales ``(o_scale, f_scale)``."""

    @abc.abstractmethod
    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        """The scales for the next round (``ACCEPT_ALL`` to accept everything)."""

    @abc.abstractmethod
    def update(self, view: LearnerView) -> None:
        """Learn from the outcome of the round just played."""


def check_view(view: Any, cls: type) -> None:
    if not isinstance(view, cls):
        raise TypeError(f"expected a {cls.__name__}, got {type(view).__name__}")
