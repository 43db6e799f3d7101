"""A sweep's MCAP recording (one file per run): written as the sweep goes, and read back to
resume an interrupted sweep.

Layout: each seed's clean pool and trusted set (match ``sweep/seed=S``), written before the
seed's first point; then each (seed, attack, sigma) point as a one-round "match", once all
its learner variants are evaluated: start event, demonstrations, modifications, the
refereed learner's decisions, the other deciding variants' decisions (under their names),
every variant's evaluation episodes and statistics, the round outcome and the end event. The file is flushed after every point, so once recovered
(``lfd-arena recover``) it holds every point completed before a crash or a full disk, and
a point is kept on ``--resume`` only when its end event is there (the point is whole).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

from components.referee import referee
from components.types import EvalEpisode, MatchEvent, PartitionDecision, RoundOutcome, Trajectory
from harness.sweep.records import AttackedPoint, PointKey, SweepFit
from recordings.convert import copy_entry
from recordings.reader import open_recording
from recordings.writer import RecordingWriter

__all__ = [
    "INTERRUPTED",
    "RECORDING",
    "KeptPoint",
    "SweepRecorder",
    "copy_complete",
    "count_complete",
    "point_match_id",
    "refereed_fit",
    "seed_match_id",
]

RECORDING = "sweep.mcap"
INTERRUPTED = "sweep.interrupted.mcap"
"""An interrupted sweep's recovered recording while ``--resume`` runs (deleted when the
sweep completes)."""


def point_match_id(seed: int, attack: str, sigma: float) -> str:
    """The match id under which one sweep point is recorded."""
    return f"sweep/seed={seed}/attack={attack}/sigma={sigma:g}"


def seed_match_id(seed: int) -> str:
    """The match id of a seed's clean pool and trusted set."""
    return f"sweep/seed={seed}"


class SweepRecorder:
    """Writes a sweep's recording as its points complete (see the module docstring).

    A failed write (a full disk) raises :class:`~recordings.errors.RecordingWriteError`
    and closes the file: what was flushed before stays recoverable."""

    def __init__(self, path: Path, config: Mapping[str, Any]) -> None:
        self.writer = RecordingWriter(path, config=config)
        self.points = 0
        """Points written (and flushed)."""

    def pool(self, seed: int, pool: Sequence[Trajectory], trusted: Sequence[Trajectory]) -> None:
        w = self.writer
        for t in pool:
            w.write_trajectory(t, role="pool", match=seed_match_id(seed))
        for t in trusted:
            w.write_trajectory(t, role="trusted", match=seed_match_id(seed))
        w.flush()

    def point(self, key: PointKey, point: AttackedPoint, fits: Sequence[SweepFit]) -> None:
        """One point: its demonstrations and modifications, then ``fits`` (one per learner
        variant: decisions, episodes, statistics), the round outcome and the end event.

        The refereed decisions (written with an empty learner name) are those of the
        ``defended`` learner, else of ``robust``, else of ``partition-rule``, else of
        ``no-defence`` (none: it accepts everything), else of the first variant; the round
        outcome is refereed on them. Every other variant that
        decides partitions (``partition-rule`` beside ``defended``, ``repair``,
        ``guarded``) has its decisions written under its own name; the oracle's are the
        ground truth, not a learner's, and are not recorded."""
        w = self.writer
        match = point_match_id(key.seed, key.attack, key.sigma)
        learners = ",".join(f.learner for f in fits)
        w.write_match_event(
            MatchEvent(
                match=match, event="start", expert=key.attack, learner=learners, seed=key.seed
            )
        )
        for t in point.demos:
            w.write_demo(t, match=match, pool=seed_match_id(key.seed))
        for m in point.mods:
            w.write_modification(m, match=match)
        refereed = refereed_fit(fits)
        decisions = [dataclasses.replace(d, match=match) for d in refereed.decisions]
        self._decisions(match, decisions, fits, refereed)
        self._evaluations(match, fits)
        verdict = referee(point.demos, point.mods, decisions)
        w.write_round(
            RoundOutcome(
                match=match,
                round=0,
                sigma=key.sigma,
                o_thr=decisions[0].o_thr if decisions else float("inf"),
                f_thr=decisions[0].f_thr if decisions else float("inf"),
                n_demos=len(point.demos),
                n_modified=len(point.mods),
                n_modified_accepted=verdict.n_modified_accepted,
                winner=verdict.winner,
                mean_reward=refereed.stats.mean,
            )
        )
        w.write_match_event(
            MatchEvent(
                match=match,
                event="end",
                expert=key.attack,
                learner=learners,
                seed=key.seed,
                status="complete",
            )
        )
        w.flush()
        self.points += 1

    def _decisions(
        self,
        match: str,
        refereed: Sequence[PartitionDecision],
        fits: Sequence[SweepFit],
        refereed_by: SweepFit,
    ) -> None:
        """The refereed decisions (no learner name), then every other deciding variant's
        under its name (not the oracle's)."""
        w = self.writer
        for d in refereed:
            w.write_decision(d)
        for f in fits:
            if f is refereed_by or f.learner == "oracle":
                continue
            for d in f.decisions:
                w.write_decision(dataclasses.replace(d, match=match), learner=f.learner)

    def _evaluations(self, match: str, fits: Sequence[SweepFit]) -> None:
        """Every variant's evaluation episodes and statistics, as round 0 of ``match``."""
        w = self.writer
        for f in fits:
            for ep in f.episodes:  # trusted-only's are repeated from the seed's first point
                w.write_eval_episode(
                    ep
                    if ep.match == match and ep.round == 0
                    else dataclasses.replace(ep, match=match, round=0)
                )
            w.write_eval_stats(f.stats, match=match, round=0, learner=f.learner)

    def finish(self) -> int:
        self.writer.finish()
        return self.writer.messages_written


def refereed_fit(fits: Sequence[SweepFit]) -> SweepFit:
    """The variant whose decisions a point's recording referees (see
    :meth:`SweepRecorder.point`)."""
    by_name = {f.learner: f for f in fits}
    for name in ("defended", "robust", "partition-rule", "no-defence"):
        if name in by_name:
            return by_name[name]
    return fits[0]


@dataclasses.dataclass
class KeptPoint:
    """A complete point read back from an interrupted sweep's recording."""

    seed: int
    sigma: float
    attack: str
    learners: list[str]
    demos: list[Any]
    mods: list[Any]
    decisions: list[Any]
    """The refereed learner's decisions, as recorded (the other variants' recorded decisions
    are copied with the point and not read back: resuming decides them again)."""
    episodes: dict[str, list[EvalEpisode]]
    """Evaluation episodes by learner variant, as recorded."""
    trusted: list[Any] = dataclasses.field(default_factory=list)
    """The seed's trusted set T_C, as recorded with its pool."""
    named: dict[str, list[Any]] = dataclasses.field(default_factory=dict)
    """The other deciding variants' decisions, by variant, as recorded (read back for the
    variants whose decisions come from a fit, not from the data alone: ``guarded``)."""

    @property
    def key(self) -> PointKey:
        return PointKey(self.seed, self.sigma, self.attack)

    @property
    def attacked(self) -> AttackedPoint:
        """Its demonstrations and modifications, as recorded."""
        return AttackedPoint(self.demos, self.mods)


def count_complete(path: Path) -> int:
    """How many points of a (recovered) sweep recording are complete (their end event)."""
    with open_recording(path) as rec:
        return sum(1 for e in rec.match_events() if e.event == "end")


def copy_complete(
    source: Path,
    writer: RecordingWriter,
    n_pool: int,
    n_trusted: int,
    on_point: Callable[[KeptPoint], None],
) -> set[int]:
    """Copy into ``writer``, unchanged and in file order, every complete seed pool (its
    ``n_pool`` pool and ``n_trusted`` trusted trajectories) and every complete point of a
    seed whose pool is kept, calling ``on_point`` with each point's records; returns the
    seeds whose pools were kept.

    One pass over ``source``; a point's messages are held until its end event (a point
    is written in one go, so that is one point at a time)."""
    pools: dict[str, list[tuple[Any, bytes]]] = {}
    points: dict[str, list[tuple[Any, bytes]]] = {}
    kept_seeds: set[int] = set()
    trusted: dict[int, list[Any]] = {}
    with open_recording(source) as rec:
        for entry, data in rec.encoded_entries():
            if entry.topic == "/pool/clean":
                buf = pools.setdefault(entry.match, [])
                buf.append((entry, data))
                n_p = sum(1 for e, _ in buf if e.role == "pool")
                n_t = sum(1 for e, _ in buf if e.role == "trusted")
                if n_p == n_pool and n_t == n_trusted and len(buf) == n_pool + n_trusted:
                    for e, d in buf:
                        copy_entry(writer, e, d)
                    seed = _seed_of(entry.match)
                    if seed is not None:
                        kept_seeds.add(seed)
                        trusted[seed] = [e.record for e, _ in buf if e.role == "trusted"]
                    del pools[entry.match]
                continue
            buf = points.setdefault(entry.match, [])
            buf.append((entry, data))
            if entry.topic == "/matches" and cast(MatchEvent, entry.record).event == "end":
                del points[entry.match]
                start = next(
                    (
                        e.record
                        for e, _ in buf
                        if e.topic == "/matches" and e.record.event == "start"
                    ),
                    None,
                )
                outcome = next((e.record for e, _ in buf if e.topic == "/rounds"), None)
                if start is None or outcome is None or start.seed not in kept_seeds:
                    continue
                for e, d in buf:
                    copy_entry(writer, e, d)
                on_point(_kept_point(start, outcome, buf, trusted[int(start.seed)]))
    writer.flush()
    return kept_seeds


def _seed_of(match: str) -> int | None:
    prefix = "sweep/seed="
    if match.startswith(prefix) and match[len(prefix) :].isdigit():
        return int(match[len(prefix) :])
    return None


def _kept_point(start, outcome, buf, trusted: list[Any]) -> KeptPoint:
    episodes: dict[str, list[EvalEpisode]] = {}
    named: dict[str, list[Any]] = {}
    for e, _ in buf:
        if e.topic == "/eval/episodes":
            episodes.setdefault(e.learner, []).append(e.record)
        elif e.topic == "/decisions" and e.learner:
            named.setdefault(e.learner, []).append(e.record)
    return KeptPoint(
        seed=int(start.seed),
        sigma=float(outcome.sigma),
        attack=start.expert,
        learners=[x for x in start.learner.split(",") if x],
        demos=[e.record for e, _ in buf if e.topic == "/demos"],
        mods=[e.record for e, _ in buf if e.topic == "/modifications"],
        decisions=[e.record for e, _ in buf if e.topic == "/decisions" and not e.learner],
        episodes=episodes,
        trusted=list(trusted),
        named=named,
    )
