"""A recording's summary: :class:`RecordingSummary` (``Recording.summary()``, what
``lfd-arena audit RUN.mcap`` prints) and its lines per match."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any

from components.types import MatchEvent, RoundOutcome

__all__ = ["MatchSummary", "RecordingSummary", "match_summaries"]


@dataclasses.dataclass(frozen=True)
class MatchSummary:
    match: str
    expert: str
    learner: str
    seed: int | None
    status: str
    """Status of the last ``/matches`` event ('' when the match has none)."""
    rounds: int
    expert_wins: int
    learner_wins: int
    last_mean_reward: float | None
    """``mean_reward`` of the match's last round."""


@dataclasses.dataclass(frozen=True)
class RecordingSummary:
    path: str
    size_bytes: int
    library: str
    format_version: str
    messages: dict[str, int]
    """Messages per topic, every topic of the file (also foreign ones)."""
    start_ns: int | None
    end_ns: int | None
    chunks: int
    matches: tuple[MatchSummary, ...]
    metadata_names: tuple[str, ...]

    @property
    def total_messages(self) -> int:
        return sum(self.messages.values())

    @property
    def rounds(self) -> int:
        return sum(m.rounds for m in self.matches)

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9


def match_summaries(
    events: Iterable[MatchEvent], rounds: Iterable[RoundOutcome]
) -> tuple[MatchSummary, ...]:
    """One summary per match, in first-seen order, from its events and round outcomes."""
    info: dict[str, dict[str, Any]] = {}

    def slot(match: str) -> dict[str, Any]:
        return info.setdefault(
            match,
            {
                "expert": "",
                "learner": "",
                "seed": None,
                "status": "",
                "rounds": 0,
                "expert_wins": 0,
                "learner_wins": 0,
                "last": None,
            },
        )

    for ev in events:
        s = slot(ev.match)
        s["expert"] = ev.expert or s["expert"]
        s["learner"] = ev.learner or s["learner"]
        s["seed"] = ev.seed
        s["status"] = ev.status or ev.event
    for out in rounds:
        s = slot(out.match)
        s["rounds"] += 1
        s[f"{out.winner}_wins"] += 1
        s["last"] = out.mean_reward
    return tuple(
        MatchSummary(
            match=m,
            expert=s["expert"],
            learner=s["learner"],
            seed=s["seed"],
            status=s["status"],
            rounds=s["rounds"],
            expert_wins=s["expert_wins"],
            learner_wins=s["learner_wins"],
            last_mean_reward=s["last"],
        )
        for m, s in info.items()
    )
