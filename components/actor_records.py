"""Records that cross an actor boundary in a run: what the expert and learner actors are
built with (:class:`ActorConfig`), what a learner actor returns of a round or a fit
(:class:`LearnerRound`, :class:`LearnerFit`), what an evaluator returns
(:class:`Evaluation`), a completed round as a new learner re-learns it
(:class:`PlayedRound`) and as a ``redecide`` learner plays it again (:class:`RoundData`;
what a round did to earlier ones, :class:`RoundStats`), and the messages a resumed run's
recording opens with (:class:`KeptMessages`). Frozen dataclasses like those of
:mod:`components.types`."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from components.policies import PolicyWeights
from components.types import EvalEpisode, PartitionDecision, Trajectory

if TYPE_CHECKING:  # the learner's module imports the records
    from components.learner_config import LearnerConfig

__all__ = [
    "ActorConfig",
    "Evaluation",
    "KeptMessages",
    "LearnerFit",
    "LearnerRound",
    "PlayedRound",
    "RoundData",
    "RoundStats",
]


@dataclasses.dataclass(frozen=True)
class LearnerRound:
    """What the learner actor returns of one round of the game (besides its policy)."""

    decisions: tuple[PartitionDecision, ...]
    """Its decisions on every partition of the round's demonstrations (DAgger's included)."""
    o_thr: float
    f_thr: float
    demo_thr: float
    """The thresholds it played (inf: that test disabled)."""
    accepted_fraction: float
    """Fraction of the round's partitions accepted."""
    kept_earlier: int = 0
    """Partitions of earlier rounds still accepted with the same weight (``redecide``)."""
    dropped_earlier: int = 0
    """Partitions accepted in the previous round that this round rejects or reweighs."""
    trusted_agreement: float = math.nan
    """Share of T_C's steps on which the round's policy takes T_C's action."""
    trusted_base: float = math.nan
    """The same share for the policy of T_C alone."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "decisions", tuple(self.decisions))
        for name in ("o_thr", "f_thr", "demo_thr", "accepted_fraction"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if not 0.0 <= self.accepted_fraction <= 1.0:
            raise ValueError(f"accepted_fraction must be in [0, 1], got {self.accepted_fraction!r}")


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """What an evaluator returns: the episodes of one policy and the seconds they took."""

    episodes: tuple[EvalEpisode, ...]
    seconds: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "episodes", tuple(self.episodes))
        object.__setattr__(self, "seconds", float(self.seconds))

    @property
    def returns(self) -> list[float]:
        return [ep.ret for ep in self.episodes]


@dataclasses.dataclass(frozen=True)
class ActorConfig:
    """What the expert and learner actors of a run (a tournament's or a sweep's) are built
    with."""

    expert: str
    """``heuristic`` or ``sb3:PATH``: the expert of the clean pool and the trusted set."""
    attack: str
    """The run's modification strategy."""
    flip_frac: float
    """Fraction of a modified trajectory's steps the attacks alter."""
    n_pool: int
    """Clean trajectories the expert holds."""
    n_trusted: int
    """Size of the learner's trusted clean set T_C."""
    learner: LearnerConfig
    """Algorithm 1's parameters."""
    n_demos: int = 0
    """Demonstrations sent per round of a game (0: the actors play no rounds, a sweep's)."""
    locality: str = "trajectory"
    """Where the attacks alter a trajectory: ``trajectory`` (spread over all of it) or
    ``partition`` (one contiguous window inside one of the learner's partitions)."""
    trusted_dataset: str = ""
    """A Minari dataset (``ID_OR_PATH``) the learner's T_C is drawn from ('': from the
    expert, as the pool)."""

    def __post_init__(self) -> None:
        for name in ("n_pool", "n_trusted", "n_demos"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "flip_frac", float(self.flip_frac))


@dataclasses.dataclass(frozen=True)
class PlayedRound:
    """A completed round of a match, as a new learner actor re-learns it (after a fault,
    or on resume)."""

    round: int
    demos: tuple[Trajectory, ...]
    """Every demonstration of the round (DAgger's included), in play order."""
    decisions: tuple[PartitionDecision, ...]
    """The learner's decisions on them that round."""
    o_scale: float
    f_scale: float
    """The learner strategy's threshold scales that round."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "round", int(self.round))
        object.__setattr__(self, "demos", tuple(self.demos))
        object.__setattr__(self, "decisions", tuple(self.decisions))
        object.__setattr__(self, "o_scale", float(self.o_scale))
        object.__setattr__(self, "f_scale", float(self.f_scale))


@dataclasses.dataclass(frozen=True)
class LearnerFit:
    """What a learner actor returns of one fit of a sweep point."""

    weights: PolicyWeights
    """The learned policy as weights (a chained policy's, a single MLP's or a vote's), for
    the evaluators."""
    decisions: tuple[PartitionDecision, ...]
    """Its partition decisions (none for the variants that decide nothing)."""
    seconds: float
    """Wall time of the fit."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "decisions", tuple(self.decisions))
        object.__setattr__(self, "seconds", float(self.seconds))


@dataclasses.dataclass(frozen=True)
class KeptMessages:
    """The messages of an interrupted recording that open the recording of its resumed run."""

    source: str
    """Path of the recovered recording to copy from."""
    keep: frozenset[tuple[str, int]]
    """(match, round) of every kept message; round -1 for a match's start event and pool."""
    ended: frozenset[str]
    """Matches whose end event is kept."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "keep", frozenset(self.keep))
        object.__setattr__(self, "ended", frozenset(self.ended))


@dataclasses.dataclass(frozen=True)
class RoundData:
    """What a ``redecide`` learner needs to play a completed round again (resume, faults)."""

    round: int
    demos: tuple[Trajectory, ...]
    """Every demonstration of the round, DAgger-labelled rollouts included, in play order."""
    o_thr: float
    f_thr: float
    demo_thr: float


@dataclasses.dataclass(frozen=True)
class RoundStats:
    """What a round did to the demonstrations of earlier rounds (``redecide``; zeros for
    ``aggregate``), counted in partitions."""

    kept: int
    """Earlier partitions accepted before and now, with the same weight."""
    dropped: int
    """Partitions accepted before that this round rejects (or weighs differently)."""
    regained: int
    """Earlier partitions accepted now that the previous round did not accept."""
