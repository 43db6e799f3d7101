"""Records that exist only in recordings (the others are in :mod:`components.types`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from components.types import (
    BitExactRecord,
    EvalStats,
    Modification,
    PartitionDecision,
    RoundOutcome,
    Trajectory,
)

__all__ = ["MATCH_EVENTS", "Entry", "EvalEpisode", "MatchEvent", "Record"]

MATCH_EVENTS = ("start", "end")


def _path(obj: Any, name: str) -> None:
    arr = np.array(getattr(obj, name), dtype=np.float32, copy=True)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    arr.setflags(write=False)
    object.__setattr__(obj, name, arr)


@dataclasses.dataclass(frozen=True, eq=False)
class EvalEpisode(BitExactRecord):
    """One evaluation episode of a learner's policy, with the lander's x/y path."""

    match: str
    round: int
    learner: str
    """Name of the learner (strategy) that was evaluated."""
    seed: int
    """Reset seed of the episode."""
    ret: float
    """Undiscounted return."""
    length: int
    """Number of steps."""
    x: np.ndarray
    """float32 (P,): lander x position at each recorded point (usually P = length + 1)."""
    y: np.ndarray
    """float32 (P,): lander y position, same length as ``x``."""

    def __post_init__(self) -> None:
        _path(self, "x")
        _path(self, "y")
        if len(self.x) != len(self.y):
            raise ValueError(f"x and y must have equal length, got {len(self.x)} and {len(self.y)}")
        for name in ("round", "seed", "length"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "ret", float(self.ret))
        object.__setattr__(self, "match", str(self.match))
        object.__setattr__(self, "learner", str(self.learner))


@dataclasses.dataclass(frozen=True, eq=False)
class MatchEvent(BitExactRecord):
    """Start or end of one match of a tournament."""

    match: str
    event: str
    """``start`` or ``end``."""
    expert: str
    """Expert (adversary) strategy."""
    learner: str
    """Learner (defence) strategy."""
    seed: int
    status: str = ""
    """Free text; the harness writes ``""`` at the start and ``complete`` at the end."""
    detail: str = ""
    """Free text; the harness writes none."""

    def __post_init__(self) -> None:
        if self.event not in MATCH_EVENTS:
            raise ValueError(f"event must be one of {MATCH_EVENTS}, got {self.event!r}")
        object.__setattr__(self, "seed", int(self.seed))
        for name in ("match", "expert", "learner", "status", "detail"):
            object.__setattr__(self, name, str(getattr(self, name)))


Record = (
    Trajectory
    | Modification
    | PartitionDecision
    | RoundOutcome
    | EvalStats
    | EvalEpisode
    | MatchEvent
)


@dataclasses.dataclass(frozen=True)
class Entry:
    """One decoded message with its context (what the record itself does not carry)."""

    topic: str
    log_time: int
    """Wall-clock nanoseconds since the Unix epoch when the message was written."""
    sequence: int
    """Position in the file's write order (1, 2, ...; one counter for all topics)."""
    match: str
    """Match id ('' outside a tournament)."""
    round: int | None
    """Round, or None on topics without rounds (``/pool/clean``, ``/matches``)."""
    role: str
    """``pool``, ``trusted`` or ``demo`` for trajectories, '' otherwise."""
    learner: str
    """Learner name on ``/eval/*`` topics, '' otherwise."""
    record: Record
