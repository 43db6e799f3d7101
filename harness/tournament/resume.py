"""Resuming an interrupted tournament from its recording.

The recording is the checkpoint: a round is *completed* when its ``/rounds`` outcome is in
an intact chunk of ``tournament.mcap`` (the recorder writes a round's demonstrations,
modifications, decisions and evaluation episodes first and flushes after the outcome).
``lfd-arena tournament --resume runs/<id>``:

1. recovers every complete chunk of the interrupted ``tournament.mcap`` (and of
   ``tournament.interrupted.mcap`` if an earlier resume was itself interrupted, keeping the
   one with more completed rounds) into ``tournament.interrupted.mcap``;
2. takes the run's configuration from the recording's run metadata (a learner strategy
   named there by a former name is mapped to its current one, see
   :data:`~components.strategies.RENAMED_LEARNER_STRATEGIES`; the matches keep the names
   the recording gives them: :attr:`ResumeState.labels`);
3. for each match, keeps its completed rounds 0..k-1 (the longest run of consecutive
   completed rounds) and drops every other message of it (a half-written round);
4. rebuilds each side's state (:meth:`Match.fast_forward`): the strategies make their
   choices again and see the recorded outcomes (the choices must equal the recorded ones,
   else the recording does not belong to this code and config), and the learner actor
   re-learns from the recorded demonstrations and decisions of those rounds
   (:meth:`DefendedLearner.restore`);
5. writes a new ``tournament.mcap`` that starts with the kept messages, unchanged, and
   continues with the remaining rounds; ``tournament.interrupted.mcap`` is deleted when
   the run completes.

Every random choice depends only on (match seed, round), so the resumed run's results
and recorded decisions equal those of an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Set
from pathlib import Path
from typing import Any, cast

from components.strategies import RENAMED_LEARNER_STRATEGIES
from components.types import PartitionDecision, RoundOutcome, Trajectory
from recordings.convert import copy_entry
from recordings.errors import RecordingError
from recordings.reader import open_recording
from recordings.recovery import recover

__all__ = [
    "INTERRUPTED",
    "MatchRecord",
    "ResumeState",
    "copy_kept",
    "load_resume_state",
    "recover_best",
]

RECORDING = "tournament.mcap"
INTERRUPTED = "tournament.interrupted.mcap"


@dataclasses.dataclass
class RoundRecord:
    outcome: RoundOutcome
    demos: list[Trajectory]
    decisions: list[PartitionDecision]
    returns: list[float]


@dataclasses.dataclass
class MatchRecord:
    """What the recording holds of one match: its completed rounds, in order."""

    match: str
    rounds: list[RoundRecord]
    ended: bool
    final: dict[str, list[float]] | None = None
    """The final evaluation's returns by policy name, when complete in the recording."""


@dataclasses.dataclass
class ResumeState:
    config: dict[str, Any]
    matches: dict[str, MatchRecord]
    source: Path
    """The recovered recording (``tournament.interrupted.mcap``) whose kept messages open
    the new recording."""
    keep: set[tuple[str, int]]
    """(match, round) of every completed round kept; round -1 stands for the match's
    start event and pool."""
    ended: set[str]
    """Matches whose end event is kept."""
    labels: dict[str, str] = dataclasses.field(default_factory=dict)
    """Learner strategy -> the former name the recording's matches call it by (in their
    ids, events and evaluation episodes), e.g. ``{"accept-all": "no-defence"}`` for a
    recording made before that rename; the resumed run records the rest under that name
    too, so that every match of the recording is named one way."""

    @property
    def completed_rounds(self) -> int:
        return sum(len(m.rounds) for m in self.matches.values())


def _recover_into(src: Path, dst: Path) -> None:
    recover(src, dst, overwrite=True)


def _completed(path: Path) -> int:
    with open_recording(path) as rec:
        return sum(1 for _ in rec.rounds())


def recover_best(
    run_dir: Path, recording: str, interrupted: str, completed: Callable[[Path], int]
) -> Path:
    """Recover every complete chunk of ``run_dir/recording`` (and of ``run_dir/interrupted``,
    left by an earlier resume that was itself interrupted) and keep the recovered file with
    more ``completed`` work as ``run_dir/interrupted``; returns that path.

    On any error (a damaged file, a full disk) the run directory is left as it was."""
    current, earlier = run_dir / recording, run_dir / interrupted
    if not current.exists() and not earlier.exists():
        raise ValueError(
            f"{str(run_dir)!r} holds no {recording}: only recorded runs can be resumed"
        )
    candidates = []
    try:
        for i, src in enumerate(p for p in (current, earlier) if p.exists()):
            tmp = run_dir / f".resume-{i}.mcap"
            try:
                _recover_into(src, tmp)
                candidates.append((completed(tmp), i, tmp))
            except RecordingError as exc:
                tmp.unlink(missing_ok=True)
                if src == earlier or not earlier.exists():
                    raise ValueError(f"cannot resume: {exc}") from None
    except BaseException:  # e.g. a full disk: the run directory as it was
        for _, _, tmp in candidates:
            tmp.unlink(missing_ok=True)
        raise
    if not candidates:
        raise ValueError(f"cannot resume {str(run_dir)!r}: no readable recording")
    candidates.sort(key=lambda c: (-c[0], c[1]))
    best = candidates[0][2]
    for _, _, tmp in candidates[1:]:
        tmp.unlink(missing_ok=True)
    best.replace(earlier)  # the recovered file is the new source of truth
    return earlier


def load_resume_state(run_dir: Path) -> ResumeState:
    """Recover the run's recording and read what can be kept (see the module docstring)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ValueError(f"{str(run_dir)!r} is not a run directory")
    if (run_dir / "results.json").exists():
        raise ValueError(
            f"{str(run_dir)!r} is a completed run (results.json exists); nothing to resume"
        )
    earlier = recover_best(run_dir, RECORDING, INTERRUPTED, _completed)

    with open_recording(earlier) as rec:
        config = rec.run_config()
        if not config:
            raise ValueError(f"cannot resume: {earlier.name} has no run configuration")
        outcomes: dict[str, dict[int, RoundOutcome]] = {}
        for o in rec.rounds():
            outcomes.setdefault(o.match, {})[o.round] = o
        events = list(rec.match_events())
        ended = {e.match for e in events if e.event == "end"}
        started = {e.match for e in events if e.event == "start"}
        labels = {
            RENAMED_LEARNER_STRATEGIES[e.learner]: e.learner
            for e in events
            if e.learner in RENAMED_LEARNER_STRATEGIES
        }
        kept: dict[str, int] = {}
        for match, by_round in outcomes.items():
            k = 0
            while k in by_round:
                k += 1
            if match in started:
                kept[match] = k
        n_rounds = int(config.get("rounds", 0))
        n_final = int(config.get("n_final_eval", 0))
        # one pass over each topic (not one per match and round), grouped by (match, round)
        wanted = {(m, r) for m, k in kept.items() for r in range(k)}
        demos_of: dict[tuple[str, int | None], list[Trajectory]] = {}
        for e in rec.entries("/demos"):
            if (e.match, e.round) in wanted:
                demos_of.setdefault((e.match, e.round), []).append(cast(Trajectory, e.record))
        decisions_of: dict[tuple[str, int], list[PartitionDecision]] = {}
        for d in rec.decisions():
            if (d.match, d.round) in wanted:
                decisions_of.setdefault((d.match, d.round), []).append(d)
        returns_of: dict[tuple[str, int], list[float]] = {}
        final_of: dict[str, dict[str, list[float]]] = {}
        for e in rec.eval_episodes():
            if (e.match, e.round) in wanted:
                returns_of.setdefault((e.match, e.round), []).append(float(e.ret))
            elif e.round == n_rounds and kept.get(e.match) == n_rounds:
                final_of.setdefault(e.match, {}).setdefault(e.learner, []).append(float(e.ret))
        matches: dict[str, MatchRecord] = {}
        for match, k in kept.items():
            rounds = [
                RoundRecord(
                    outcomes[match][r],
                    demos_of.get((match, r), []),
                    decisions_of.get((match, r), []),
                    returns_of.get((match, r), []),
                )
                for r in range(k)
            ]
            by_learner = final_of.get(match)
            # complete only: every policy's n_final_eval episodes (else evaluated again)
            final = (
                by_learner
                if by_learner and n_final and all(len(v) == n_final for v in by_learner.values())
                else None
            )
            matches[match] = MatchRecord(match, rounds, ended=match in ended and k > 0, final=final)
        keep = {(m, r) for m, k in kept.items() for r in range(-1, k) if k > 0}
        keep |= {(m, n_rounds) for m, mr in matches.items() if mr.final is not None}
        ended = {m for m, rec_ in matches.items() if rec_.ended}
    return ResumeState(
        config=config, matches=matches, source=earlier, keep=keep, ended=ended, labels=labels
    )


def _kept(entry, keep: Set[tuple[str, int]], ended: Set[str]) -> bool:
    """Whether a message of the interrupted recording is copied into the resumed one."""
    if entry.topic == "/matches":
        if (entry.match, 0) not in keep:
            return False
        return entry.record.event == "start" or entry.match in ended
    if entry.round is None or entry.topic == "/pool/clean":
        return (entry.match, -1) in keep
    return (entry.match, int(entry.round)) in keep


def copy_kept(source: str | Path, writer, keep: Set[tuple[str, int]], ended: Set[str]) -> int:
    """Copy the kept messages of ``source`` into ``writer`` unchanged (a reference to a match
    that is not kept written again, :func:`~recordings.convert.copy_entry`);
    returns how many."""
    n = 0
    with open_recording(source) as rec:
        for entry, data in rec.encoded_entries():
            if _kept(entry, keep, ended):
                copy_entry(writer, entry, data)
                n += 1
    writer.flush()
    return n
