"""What a replay reads, in one pass over the recording: an overview of every match (its round
outcomes and per-partition distances, :class:`RoundSummary`) and everything drawn of the shown
matches (:class:`~recordings.replay_rounds.ReplayRound`), chosen by a :class:`Selection`.

Which matches are shown (drawn with their paths):

- ``Selection(match=M)``: match ``M`` (an id the recording does not hold is an error);
- ``Selection(all_matches=True)``: every match;
- neither: the first match whose demonstrations the recording holds, in write order (the first
  match to play a round), or, in a recording without demonstrations, the first match met.

``round`` and ``trajectory`` narrow everything, the overview included, as before: a round
filter keeps that round; a trajectory filter keeps that demonstration and the rounds holding it.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from typing import Any

from components.types import Modification, PartitionDecision, RoundOutcome, Trajectory
from recordings.errors import RecordingError
from recordings.records import Entry
from recordings.replay_rounds import ReplayRound, finite

__all__ = ["ReplayData", "RoundSummary", "Selection", "collect", "collect_rounds"]

OVERVIEW_TOPICS = ("/matches", "/decisions", "/rounds")
"""What a replay reads of every match: the series and outcomes of the overview."""
DRAWN_TOPICS = ("/demos", "/modifications", "/eval/episodes")
"""What it reads of the matches whose paths it draws only (the reader builds no record of
another match's messages)."""
TOPICS = OVERVIEW_TOPICS + DRAWN_TOPICS
"""Every topic a replay reads."""

LISTED_MATCHES = 5
"""How many match ids an unknown ``--match`` error names."""


@dataclasses.dataclass(frozen=True)
class Selection:
    """What to replay: ``match`` shows that match's paths, ``all_matches`` every match's,
    neither the first match's; ``round`` and ``trajectory`` (a demonstration id) narrow
    everything. ``None`` means no filter."""

    match: str | None = None
    round: int | None = None
    trajectory: int | None = None
    all_matches: bool = False

    def __post_init__(self) -> None:
        if self.all_matches and self.match is not None:
            raise RecordingError("--match and --all exclude each other: give one of them")

    def describe(self) -> str:
        """``match m, round 2`` (the filters given), or ``''``."""
        return ", ".join(
            f"{k} {v}"
            for k, v in (
                ("match", self.match),
                ("round", self.round),
                ("trajectory", self.trajectory),
            )
            if v is not None
        )


@dataclasses.dataclass
class RoundSummary:
    """The overview of one (match, round), kept for every match: the round's outcome and the
    refereed decisions' finite distances per partition index."""

    match: str
    round: int
    outcome: RoundOutcome | None = None
    o_thr: float = math.nan
    """The first decision's threshold (used when the round has no outcome)."""
    f_thr: float = math.nan
    n_decisions: int = 0
    occupancy: defaultdict[int, list[float]] = dataclasses.field(
        default_factory=lambda: defaultdict(list)
    )
    frechet: defaultdict[int, list[float]] = dataclasses.field(
        default_factory=lambda: defaultdict(list)
    )

    def add(self, dec: PartitionDecision) -> None:
        if self.n_decisions == 0:
            self.o_thr, self.f_thr = dec.o_thr, dec.f_thr
        self.n_decisions += 1
        if finite(dec.occupancy):
            self.occupancy[dec.partition].append(dec.occupancy)
        if finite(dec.frechet):
            self.frechet[dec.partition].append(dec.frechet)

    @property
    def empty(self) -> bool:
        return self.outcome is None and self.n_decisions == 0


@dataclasses.dataclass
class ReplayData:
    """What :func:`collect` read: ``matches`` every match met (write order), ``shown`` the
    matches drawn with their paths (sorted), ``rounds`` the shown matches' rounds and
    ``summaries`` every match's, both keyed and sorted by (match, round)."""

    matches: list[str]
    shown: list[str]
    rounds: dict[tuple[str, int], ReplayRound]
    summaries: dict[tuple[str, int], RoundSummary]

    @property
    def n_records(self) -> int:
        return sum(r.n_records for r in self.rounds.values())


class _Collector:
    """The state of the one pass: a slot per (match, round) for the overview and, for the
    shown matches, the records drawn. Until the first match is picked (the default), the
    drawn records of every match wait in ``pending``; the pick keeps its match's only."""

    def __init__(self, sel: Selection) -> None:
        self.sel = sel
        self.matches: dict[str, None] = {}  # every match met, in write order
        self.pick: str | None = sel.match
        self.rounds: dict[tuple[str, int], ReplayRound] = {}
        self.pending: dict[str, dict[tuple[str, int], ReplayRound]] = {}
        self.summaries: dict[tuple[str, int], RoundSummary] = {}
        self.traj_slots: set[tuple[str, int]] = set()  # rounds holding the trajectory

    def _drawn(self, m: str) -> bool:
        return self.sel.all_matches or self.pick is None or m == self.pick

    def slot(self, m: str, r: int) -> ReplayRound | None:
        """The drawn round of ``(m, r)``, or None for a match not drawn."""
        if not self._drawn(m):
            return None
        key = (m, r)
        store = self.rounds if self.sel.all_matches or self.pick is not None else None
        if store is None:
            store = self.pending.setdefault(m, {})
        if key not in store:
            store[key] = ReplayRound(m, r)
        return store[key]

    def summary(self, m: str, r: int) -> RoundSummary:
        key = (m, r)
        if key not in self.summaries:
            self.summaries[key] = RoundSummary(m, r)
        return self.summaries[key]

    def choose(self, m: str) -> None:
        """Pick ``m`` as the shown match (the default): keep its waiting records only."""
        self.pick = m
        self.rounds = self.pending.pop(m, {})
        self.pending = {}

    def add(self, e: Entry) -> None:
        self.matches.setdefault(e.match, None)
        if e.topic == "/matches" or e.round is None:
            return
        sel, r = self.sel, int(e.round)
        if sel.round is not None and r != sel.round:
            return
        if e.topic == "/demos":
            self._demo(e.match, r, e.record)
        elif e.topic == "/modifications":
            self._modification(e.match, r, e.record)
        elif e.topic == "/decisions" and e.learner == "":
            self._decision(e.match, r, e.record)
        elif e.topic == "/rounds":
            self.summary(e.match, r).outcome = e.record  # type: ignore[assignment]
            if (s := self.slot(e.match, r)) is not None:
                s.outcome = e.record  # type: ignore[assignment]
        elif e.topic == "/eval/episodes":
            if (s := self.slot(e.match, r)) is not None:
                s.episodes.append(e.record)  # type: ignore[arg-type]

    def _wanted(self, m: str, r: int, traj_id: int) -> bool:
        if self.sel.trajectory is not None and traj_id != self.sel.trajectory:
            return False
        self.traj_slots.add((m, r))
        return True

    def _demo(self, m: str, r: int, demo: Any) -> None:
        if not isinstance(demo, Trajectory) or not self._wanted(m, r, demo.id):
            return
        if self.pick is None and not self.sel.all_matches:
            self.choose(m)
        if (s := self.slot(m, r)) is not None:
            s.demos.append(demo)

    def _modification(self, m: str, r: int, mod: Any) -> None:
        if isinstance(mod, Modification) and self._wanted(m, r, mod.traj_id):
            if (s := self.slot(m, r)) is not None:
                s.mods[mod.traj_id] = mod

    def _decision(self, m: str, r: int, dec: Any) -> None:
        if isinstance(dec, PartitionDecision) and self._wanted(m, r, dec.traj_id):
            self.summary(m, r).add(dec)
            if (s := self.slot(m, r)) is not None:
                s.decisions[dec.traj_id].append(dec)

    def result(self, where: str) -> ReplayData:
        sel = self.sel
        if sel.match is not None and sel.match not in self.matches:
            raise RecordingError(_unknown_match(where, sel.match, list(self.matches)))
        if self.pick is None and not sel.all_matches and self.pending:
            # no demonstrations: the first match met (a match event counts) with anything
            self.choose(next(m for m in self.matches if m in self.pending))
        keep = self.traj_slots if sel.trajectory is not None else None
        rounds = {k: v for k, v in self.rounds.items() if keep is None or k in keep}
        summaries = {
            k: v for k, v in self.summaries.items() if (keep is None or k in keep) and not v.empty
        }
        for rnd in rounds.values():
            for decs in rnd.decisions.values():
                decs.sort(key=lambda d: d.partition)
        shown = sorted({m for m, _ in rounds})
        return ReplayData(
            matches=list(self.matches),
            shown=shown,
            rounds=dict(sorted(rounds.items())),
            summaries=dict(sorted(summaries.items())),
        )


def _unknown_match(where: str, match: str, matches: list[str]) -> str:
    named = ", ".join(repr(m) for m in matches[:LISTED_MATCHES])
    more = f", ... ({len(matches)} in all)" if len(matches) > LISTED_MATCHES else ""
    return (
        f"{where}: no match {match!r} in the recording (its matches: {named or 'none'}{more}; "
        "`lfd-arena audit` lists them)"
    )


def _first_drawn(rec: Any, sel: Selection) -> str | None:
    """The match the default replay draws: that of the first demonstration (of
    ``sel.trajectory`` when given); None when there is none."""
    for e in rec.entries("/demos"):
        if sel.trajectory is None or e.record.id == sel.trajectory:
            return e.match
    return None


def collect(rec: Any, sel: Selection) -> ReplayData:
    """Read what a replay of ``rec`` under ``sel`` draws: :data:`OVERVIEW_TOPICS` of every
    match, then :data:`DRAWN_TOPICS` of the drawn match only (of every match with
    ``all_matches``)."""
    if not sel.all_matches and sel.match is None:
        pick = _first_drawn(rec, sel)
        if pick is not None:  # else the first match met, once every match is known
            sel = dataclasses.replace(sel, match=pick)
    c = _Collector(sel)
    for e in rec.entries(OVERVIEW_TOPICS):
        c.add(e)
    for e in rec.entries(DRAWN_TOPICS, match=None if sel.all_matches else sel.match):
        c.add(e)
    return c.result(str(rec.path))


def collect_rounds(
    rec: Any, *, match: str | None, round: int | None, trajectory: int | None
) -> dict[tuple[str, int], ReplayRound]:
    """The drawn rounds of ``match`` (``None``: of every match) under the filters."""
    sel = Selection(match=match, round=round, trajectory=trajectory, all_matches=match is None)
    return collect(rec, sel).rounds
