"""An example plug-in learner strategy: stricter after a round in which more of the
demonstrations were rejected than it expected, looser otherwise (it never sees the
referee's bit)."""

from __future__ import annotations

from typing import Any

import numpy as np

from components.strategies.base import LearnerStrategy, check_view
from components.strategies.views import LearnerView

START = 0.9
"""The scale of both thresholds in the first round."""
STEP = 0.1
"""How far one round moves the scales."""


class AcceptanceStrategy(LearnerStrategy):
    """Both threshold scales start at :data:`START`; after a round that accepted less than
    ``target`` of the demonstrations' partitions they tighten by :data:`STEP`, after one
    that accepted more they loosen by it (kept within [0.5, 1.5])."""

    name = "acceptance"

    def __init__(self, target: float = 0.7) -> None:
        self.target = float(target)
        self.scale = START

    def config(self) -> dict[str, Any]:
        return {"target": self.target}

    def choose(self, rng: np.random.Generator) -> tuple[float, float]:
        return (self.scale, self.scale)

    def update(self, view: LearnerView) -> None:
        check_view(view, LearnerView)
        step = -STEP if view.accepted_fraction < self.target else STEP
        self.scale = round(min(1.5, max(0.5, self.scale + step)), 12)
