"""Records of a running sweep: point keys, jobs, learner fits and what a point keeps."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple

from components.types import EvalEpisode, EvalStats, Modification, PartitionDecision, Trajectory
from harness.sweep.results import Detection, PointRow

__all__ = [
    "AttackedPoint",
    "FitTask",
    "Job",
    "LearnerResult",
    "PointKey",
    "PointResult",
    "SweepFit",
]


@dataclasses.dataclass(frozen=True, order=True)
class PointKey:
    """A sweep point: its seed, the attack's strength sigma and the attack (ordered as the
    tuple of the three)."""

    seed: int
    sigma: float
    attack: str


@dataclasses.dataclass(frozen=True)
class Job:
    """A sweep point and the learner variants trained on it."""

    key: PointKey
    learners: tuple[str, ...]

    @property
    def seed(self) -> int:
        return self.key.seed


class FitTask(NamedTuple):
    """One learner fit the sweep runs: a point and the learner variant trained on it."""

    key: PointKey
    learner: str


@dataclasses.dataclass(frozen=True)
class AttackedPoint:
    """A point's demonstrations (its seed's clean pool, the fraction sigma modified) and
    their modifications (the ground truth, the driver's alone), held until it is
    recorded."""

    demos: Sequence[Trajectory]
    mods: Sequence[Modification]


@dataclasses.dataclass(frozen=True)
class SweepFit:
    """One learner variant of a point, fitted and evaluated: what its recording and its
    outputs are made of."""

    learner: str
    stats: EvalStats
    """Of its evaluation episodes."""
    episodes: tuple[EvalEpisode, ...]
    decisions: tuple[PartitionDecision, ...]
    """Its partition decisions (none for a variant that decides nothing)."""
    seconds: float
    """Wall time of its fit and evaluation (0: repeated from its seed's first point, or read
    back from an interrupted run's recording)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "episodes", tuple(self.episodes))
        object.__setattr__(self, "decisions", tuple(self.decisions))
        object.__setattr__(self, "seconds", float(self.seconds))

    def repeated(self) -> SweepFit:
        """The same result at another point of its seed (``trusted-only``): no time spent."""
        return dataclasses.replace(self, seconds=0.0)


@dataclasses.dataclass(frozen=True)
class LearnerResult:
    """What the outputs keep of one learner variant of a recorded point (its episodes and
    decisions are dropped)."""

    learner: str
    stats: EvalStats
    seconds: float
    detection: Detection | None
    """Of its decisions, against the point's ground truth (None: it decides nothing)."""


@dataclasses.dataclass(frozen=True)
class PointResult:
    """What the outputs keep of a recorded point: the attack's cost and a result per
    learner variant."""

    key: PointKey
    cost_per_demo: float
    n_modified: int
    results: tuple[LearnerResult, ...]

    def rows(self) -> list[PointRow]:
        """Its rows of ``sweep.json``, one per learner variant."""
        return [
            PointRow(
                sigma=self.key.sigma,
                learner=r.learner,
                seed=self.key.seed,
                attack=self.key.attack,
                mean=r.stats.mean,
                std=r.stats.std,
                median=r.stats.median,
                max=r.stats.max,
                min=r.stats.min,
                ci95=r.stats.ci95,
                episodes=r.stats.episodes,
                cost_per_demo=self.cost_per_demo,
                n_modified=self.n_modified,
                seconds=round(r.seconds, 2),
                detection=r.detection,
            )
            for r in self.results
        ]
