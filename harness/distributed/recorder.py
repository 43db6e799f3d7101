"""The Ray actor that is the one writer of a tournament's MCAP recording."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import ray

from components.actor_records import KeptMessages, LearnerRound
from components.types import EvalEpisode, MatchEvent, Modification, RoundOutcome, Trajectory
from harness.tournament.resume import copy_kept
from recordings.writer import RecordingWriter

__all__ = ["Recorder", "RecorderActor"]


class Recorder:
    """The single writer of the run's MCAP file; every record of every actor goes through it
    (as :data:`RecorderActor`).

    A write that fails (a full disk) raises :class:`~recordings.errors.RecordingWriteError`
    from that call and every later one; the file keeps every round flushed before."""

    def __init__(
        self,
        path: str,
        config: Mapping[str, Any],
        flush_every_messages: int = 256,
        flush_every_seconds: float = 5.0,
        resume: KeptMessages | None = None,
    ) -> None:
        self.writer = RecordingWriter(
            path,
            config=config,
            flush_every_messages=flush_every_messages,
            flush_every_seconds=flush_every_seconds,
        )
        if resume is not None:
            # a resumed run: the new file opens with the kept messages of the old one
            copy_kept(resume.source, self.writer, resume.keep, resume.ended)

    def pool(self, trajs: Sequence[Trajectory], trusted: Sequence[Trajectory], match: str) -> int:
        for t in trajs:
            self.writer.write_trajectory(t, role="pool", match=match)
        for t in trusted:
            self.writer.write_trajectory(t, role="trusted", match=match)
        return self.writer.messages_written

    def round(
        self,
        outcome: RoundOutcome,
        demos: Sequence[Trajectory],
        mods: Sequence[Modification],
        result: LearnerRound,
        episodes: Sequence[EvalEpisode],
    ) -> int:
        """One completed round of match ``outcome.match``: flushed once its outcome is written."""
        w = self.writer
        for t in demos:
            w.write_demo(t, match=outcome.match, round=outcome.round)
        for m in mods:
            w.write_modification(m, match=outcome.match, round=outcome.round)
        for d in result.decisions:
            w.write_decision(d)
        for ep in episodes:
            w.write_eval_episode(ep)
        w.write_round(outcome)
        w.flush()
        return w.messages_written

    def final(self, episodes: Sequence[EvalEpisode]) -> int:
        """The final evaluation of a match (its episodes recorded as round R, of the match's
        learner and, for a reference match, of ``trusted-only``)."""
        for ep in episodes:
            self.writer.write_eval_episode(ep)
        self.writer.flush()
        return self.writer.messages_written

    def match_event(self, event: MatchEvent) -> int:
        self.writer.write_match_event(event)
        return self.writer.messages_written

    def finish(self) -> int:
        self.writer.finish()
        return self.writer.messages_written


RecorderActor = ray.remote(num_cpus=0)(Recorder)
"""The recorder as a Ray actor (pinned to the driver's node by the tournament)."""
