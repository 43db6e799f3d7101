"""What a decoded message is: :class:`Entry` (a record with its context) and the
:data:`Record` union; the records themselves are in :mod:`components.types`."""

from __future__ import annotations

import dataclasses

from components.types import (
    MATCH_EVENTS,
    EvalEpisode,
    EvalStats,
    MatchEvent,
    Modification,
    PartitionDecision,
    RoundOutcome,
    Trajectory,
)

__all__ = ["MATCH_EVENTS", "Entry", "EvalEpisode", "MatchEvent", "Record"]

Record = (
    Trajectory
    | Modification
    | PartitionDecision
    | RoundOutcome
    | EvalStats
    | EvalEpisode
    | MatchEvent
)
"""What a message decodes to. (:func:`recordings.codec.decode` also gives a
:class:`~recordings.delta.TrajectoryRef` for a reference, which a
:class:`~recordings.reader.Recording` resolves to the :class:`~components.types.Trajectory`
it stands for before handing it out.)"""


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
