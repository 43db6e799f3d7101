"""The transition check: does a demonstration move the way the trusted set T_C moves?

Algorithm 1's distances look at which actions a partition takes in the cells it visits
(o) and at the shape of its curve (f). Neither asks whether consecutive states can follow
one another at all, and a state tampered with in place (noise on the observation, the
actions kept) mostly passes both. The physics can: LunarLander's position and angle at
step t + 1 follow from those at step t and the velocities almost exactly (the simulator
integrates one from the other), whatever the engines do.

The check fits, on T_C alone, a linear model of the change of the position-like
dimensions ``dims`` (x, y, angle) from the velocity dimensions ``rates`` (vx, vy, angular
velocity) before and after the step, plus a constant. A step is *anomalous* when one of
its residuals exceeds ``tolerance`` times the standard deviation of that dimension's
per-step change in T_C (a tenth by default: a clean step's residual is a few parts in a
million, the noise of float32 observations; state noise of a twentieth of the pool's
spread is thousands of times larger). A demonstration is rejected whole when its fraction
of anomalous steps exceeds the larger of ``floor`` and the largest fraction among T_C's
own trajectories, each scored by a model fitted on the others (touchdown, where the legs'
contact corrects positions, gives clean trajectories a few anomalous steps).

An attacker that knows the check can keep the states consistent, e.g. by shifting a
position by the same amount over a window (only the window's two ends are then
anomalous); such a shift changes which actions are taken where, which ``o`` sees.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from components.types import PartitionDecision, Trajectory, Verdict

__all__ = ["POSITION_DIMS", "RATE_DIMS", "TransitionCheck"]

POSITION_DIMS = (0, 1, 4)
"""LunarLander's x, y and angle: integrated from the velocities."""
RATE_DIMS = (2, 3, 5)
"""LunarLander's vx, vy and angular velocity."""


def _design(traj: Trajectory, rates: Sequence[int], dims: Sequence[int]):
    s = np.asarray(traj.obs, dtype=np.float64)
    r = list(rates)
    x = np.concatenate([s[1:, r], s[:-1, r], np.ones((len(s) - 1, 1))], axis=1)
    y = s[1:, list(dims)] - s[:-1, list(dims)]
    return x, y


def _fit(trajs: Sequence[Trajectory], rates, dims) -> np.ndarray:
    xs, ys = zip(*(_design(t, rates, dims) for t in trajs), strict=True)
    coef, *_ = np.linalg.lstsq(np.concatenate(xs), np.concatenate(ys), rcond=None)
    return coef


@dataclasses.dataclass(frozen=True)
class TransitionCheck:
    """The fitted check (see the module docstring); build it with :meth:`fit`."""

    coef: np.ndarray
    """Linear model of the per-step change, shape (2 * len(rates) + 1, len(dims))."""
    unit: np.ndarray
    """Per-dimension standard deviation of T_C's per-step change, shape (len(dims),)."""
    threshold: float
    """A demonstration whose anomalous fraction exceeds this is rejected whole."""
    tolerance: float = 0.1
    dims: tuple[int, ...] = POSITION_DIMS
    rates: tuple[int, ...] = RATE_DIMS

    def __post_init__(self) -> None:
        if not (np.isfinite(self.tolerance) and self.tolerance > 0):
            raise ValueError(f"tolerance must be finite and > 0, got {self.tolerance!r}")
        if len(self.dims) != len(self.rates):
            raise ValueError("dims and rates must have the same length")

    @classmethod
    def fit(
        cls,
        trusted: Sequence[Trajectory],
        *,
        tolerance: float = 0.1,
        floor: float = 0.05,
        dims: Sequence[int] = POSITION_DIMS,
        rates: Sequence[int] = RATE_DIMS,
    ) -> TransitionCheck:
        """Fit on the trusted set (at least 2 trajectories); the threshold is the larger of
        ``floor`` and the largest held-out anomalous fraction of a trusted trajectory."""
        if len(trusted) < 2:
            raise ValueError("the transition check needs at least 2 trusted trajectories")
        if not (0.0 <= floor < 1.0):
            raise ValueError(f"floor must be in [0, 1), got {floor!r}")
        dims, rates = tuple(int(d) for d in dims), tuple(int(r) for r in rates)
        unit = np.concatenate([_design(t, rates, dims)[1] for t in trusted]).std(axis=0) + 1e-12
        held_out = []
        for j, t in enumerate(trusted):
            others = [u for k, u in enumerate(trusted) if k != j]
            probe = cls(_fit(others, rates, dims), unit, 1.0, tolerance, dims, rates)
            held_out.append(float(probe.anomalies(t).mean()))
        threshold = max(float(floor), max(held_out))
        return cls(_fit(trusted, rates, dims), unit, threshold, tolerance, dims, rates)

    def anomalies(self, traj: Trajectory) -> np.ndarray:
        """(T,) bool: the steps whose transition the model cannot explain."""
        x, y = _design(traj, self.rates, self.dims)
        return np.asarray((np.abs(y - x @ self.coef) / self.unit > self.tolerance).any(axis=1))

    def fractions(self, demos: Sequence[Trajectory]) -> np.ndarray:
        """(len(demos),): each demonstration's fraction of anomalous steps."""
        return np.array([float(self.anomalies(t).mean()) for t in demos])

    def passes(self, demos: Sequence[Trajectory]) -> np.ndarray:
        """(len(demos),) bool: the demonstrations the check keeps."""
        return self.fractions(demos) <= self.threshold

    def apply(
        self, demos: Sequence[Trajectory], decisions: Sequence[PartitionDecision]
    ) -> list[PartitionDecision]:
        """``decisions`` (of ``demos``, by trajectory id) with every partition of a
        demonstration the check rejects turned into REJECT (beta 0)."""
        failed = {t.id for t, ok in zip(demos, self.passes(demos), strict=True) if not ok}
        return [
            dataclasses.replace(d, verdict=Verdict.REJECT, beta=0.0) if d.traj_id in failed else d
            for d in decisions
        ]
