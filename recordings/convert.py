"""Records moved from one recording into another: :func:`copy_entry` (a resumed run's
kept messages), :func:`write_entry`, and :func:`rewrite` (``lfd-arena upgrade``: a whole
recording in the current format).

Every message is decoded (references resolved) and written again, in the same order, by a
:class:`~recordings.writer.RecordingWriter`. Compact (the default), a version-1 recording
comes out with its repeated clean trajectories and its demonstrations written as references
(:mod:`recordings.delta`) and its states and paths delta-coded (:mod:`recordings.arrays`);
otherwise with every trajectory whole and every array raw, as version 1 wrote them. The
records read back are the same either way, which is what the tests check and what lets the
benchmark compare the two layouts on one run.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import cast

from google.protobuf.message import DecodeError

from components.types import (
    EvalStats,
    MatchEvent,
    Modification,
    PartitionDecision,
    RoundOutcome,
    Trajectory,
)
from recordings._io import atomic_path
from recordings.errors import RecordingError
from recordings.reader import open_recording
from recordings.records import Entry, EvalEpisode
from recordings.schema import SCHEMA_VERSION, TOPIC_TYPES, message_class
from recordings.writer import FORMAT_METADATA, RecordingWriter

__all__ = ["RewriteReport", "copy_entry", "rewrite", "write_entry"]


@dataclasses.dataclass(frozen=True)
class RewriteReport:
    messages: int
    bytes_in: int
    bytes_out: int

    @property
    def ratio(self) -> float:
        """Size of the output over the input's."""
        return self.bytes_out / self.bytes_in if self.bytes_in else float("nan")


def copy_entry(writer: RecordingWriter, entry: Entry, data: bytes) -> int:
    """A message read from another recording (``entry``, as its reader resolved it, and
    its encoded ``data``): copied unchanged, unless it is of an earlier format version
    or a reference to a trajectory this recording does not hold; then it is written
    again from ``entry`` (:func:`write_entry`)."""
    if entry.topic not in TOPIC_TYPES:
        raise RecordingError(f"unknown topic {entry.topic!r}")
    try:  # the fields that decide; write_encoded decodes and checks the whole message
        msg = message_class(TOPIC_TYPES[entry.topic]).FromString(data)
    except DecodeError as exc:
        raise RecordingError(f"corrupt {entry.topic} message: {exc}") from None
    ref = entry.topic in ("/pool/clean", "/demos") and msg.ref
    missing = ref and not writer.holds(msg.ref_match, msg.id)
    if missing or msg.schema_version != SCHEMA_VERSION:
        return write_entry(writer, entry)
    return writer.write_encoded(entry.topic, data)


def write_entry(writer: RecordingWriter, entry: Entry) -> int:
    """A decoded message (e.g. of another recording) written through the ``write_*``
    method of its topic, in this writer's format."""
    r, rnd = entry.record, int(entry.round or 0)
    if entry.topic == "/pool/clean":
        return writer.write_trajectory(
            cast(Trajectory, r), role=entry.role, match=entry.match, round=rnd
        )
    if entry.topic == "/demos":
        demo = cast(Trajectory, r)
        pool = pool_of(writer, entry.match, demo.id)
        return writer.write_demo(demo, match=entry.match, round=rnd, pool=pool)
    if entry.topic == "/modifications":
        return writer.write_modification(cast(Modification, r), match=entry.match, round=rnd)
    if entry.topic == "/decisions":
        return writer.write_decision(cast(PartitionDecision, r), learner=entry.learner)
    if entry.topic == "/rounds":
        return writer.write_round(cast(RoundOutcome, r))
    if entry.topic == "/eval/episodes":
        return writer.write_eval_episode(cast(EvalEpisode, r))
    if entry.topic == "/eval/stats":
        stats = cast(EvalStats, r)
        return writer.write_eval_stats(stats, match=entry.match, round=rnd, learner=entry.learner)
    if entry.topic == "/matches":
        return writer.write_match_event(cast(MatchEvent, r))
    raise RecordingError(f"unknown topic {entry.topic!r}")


def pool_of(writer: RecordingWriter, match: str, traj_id: int) -> str | None:
    """The match whose clean trajectory ``traj_id`` a demonstration of ``match`` was drawn
    from, among what ``writer`` holds: ``match`` itself (a tournament's), else its longest
    ``/``-separated prefix (a sweep point's seed, ``sweep/seed=S``), else the run-wide pool
    (``""``); None if none holds it."""
    parts = match.split("/")
    for k in range(len(parts), 0, -1):
        if writer.holds("/".join(parts[:k]), traj_id):
            return "/".join(parts[:k])
    return "" if writer.holds("", traj_id) else None


def rewrite(
    source: str | os.PathLike[str],
    dest: str | os.PathLike[str],
    *,
    compact: bool = True,
    overwrite: bool = False,
) -> RewriteReport:
    """Write ``source``'s records to ``dest`` in the current format (nothing is left at
    ``dest`` if it fails). The run's metadata is kept; the format record is the writer's."""
    n = 0
    with open_recording(source) as rec, atomic_path(dest, overwrite=overwrite) as tmp:
        with RecordingWriter(tmp, compact=compact) as w:
            for name, data in rec.metadata_records():
                if name != FORMAT_METADATA:  # strings: stored as they are
                    w.write_metadata(name, data)
            for entry in rec.entries():
                write_entry(w, entry)
                n += 1
    return RewriteReport(n, Path(source).stat().st_size, Path(dest).stat().st_size)
