"""Audit a recording: summary, the story of one demonstration, detection quality, export.

Every function takes an open :class:`recordings.reader.Recording` and returns text or rows;
the ``lfd-arena audit`` command (:mod:`recordings.cli`) prints them.

A partition counts as *modified* when any step of the ground-truth ``Modification`` of its
demonstration (same match, round and trajectory id) lies in ``[start, stop)``. Detection
treats "rejected" as the positive prediction (:class:`components.detection.Confusion`):
precision = modified-and-rejected / rejected, recall = modified-and-rejected / modified.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import importlib.util
import math
import os
from collections import defaultdict
from pathlib import Path
from typing import Any, cast

import numpy as np

from components.detection import Confusion
from components.types import Modification, PartitionDecision, Trajectory
from recordings._io import atomic_output
from recordings.audit_rules import (
    DemoCheck,
    check_lines,
    cmp,
    owner_of,
    redecided,
    table,
    transition_lines,
)
from recordings.errors import RecordingError
from recordings.reader import Recording

__all__ = [
    "EXPORT_COLUMNS",
    "DetectionReport",
    "decision_rows",
    "detection",
    "export_decisions",
    "summary_text",
    "trajectory_story",
]

EXPORT_COLUMNS: tuple[str, ...] = (
    "match",
    "round",
    "traj_id",
    "partition",
    "start",
    "stop",
    "occupancy",
    "frechet",
    "o_thr",
    "f_thr",
    "verdict",
    "beta",
    "accepted",
    "modified",
    "modified_steps",
    "attack",
)
"""Columns of ``audit --export``; ``modified`` (bool) and ``modified_steps`` (how many
modified steps fall in the partition) are the ground truth, ``attack`` its strategy."""


def _fmt_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"  # pragma: no cover


def _iso(ns: int | None) -> str:
    if ns is None:
        return "-"
    return _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.UTC).isoformat(timespec="seconds")


def _match_name(m: str) -> str:
    return m if m else "(none)"


# -- summary ------------------------------------------------------------------------------


def summary_text(rec: Recording) -> str:
    """Matches, rounds, messages per topic and time span."""
    s = rec.summary()
    lines = [
        f"recording: {s.path} ({_fmt_bytes(s.size_bytes)}, {s.chunks} chunks, format v{s.format_version})",
        f"written by: {s.library}",
        f"time span: {_iso(s.start_ns)} .. {_iso(s.end_ns)} ({s.duration_s:.1f} s)",
        f"messages: {s.total_messages}",
    ]
    lines += [
        "  " + line
        for line in table(["topic", "messages"], ([t, n] for t, n in s.messages.items()))
    ]
    lines.append(f"matches: {len(s.matches)}, rounds: {s.rounds}")
    if s.matches:
        rows = [
            [
                _match_name(m.match),
                m.expert or "-",
                m.learner or "-",
                "-" if m.seed is None else m.seed,
                m.status or "-",
                m.rounds,
                m.expert_wins,
                m.learner_wins,
                "-" if m.last_mean_reward is None else f"{m.last_mean_reward:.1f}",
            ]
            for m in s.matches
        ]
        header = [
            *("match", "expert", "learner", "seed", "status", "rounds"),
            *("expert wins", "learner wins", "last mean reward"),
        ]
        lines += ["  " + line for line in table(header, rows)]
    if "learners" in (rec.run_config() or {}):  # a sweep: its variants' decision streams
        named = [name for name in rec.decision_learners() if name]
        if named:
            lines.append(
                "decisions: the refereed learner's, and recorded for "
                + ", ".join(named)
                + " (audit them with --learner NAME)"
            )
    lines.append("metadata: " + (", ".join(s.metadata_names) or "none"))
    return "\n".join(lines)


def _check_stream(rec: Recording, learner: str, seen: bool) -> None:
    """After a read of ``learner``'s decisions that found some (``seen``) or none: ``""``
    (the refereed decisions) always passes; a variant's name must be one a sweep recorded.
    Only a read that found nothing looks (a second pass over the decisions) for the names
    the recording holds, since a name that yields a decision is one of them."""
    if not learner or seen:
        return
    named = [name for name in rec.decision_learners() if name]
    if learner not in named:
        held = ", ".join(named) if named else "none besides the refereed learner's"
        raise RecordingError(
            f"{rec.path}: no decisions recorded for learner {learner!r} (other learners' "
            f"decisions in this recording: {held}; omit --learner for the refereed ones)"
        )


# -- ground truth ---------------------------------------------------------------------------


def _modifications(
    rec: Recording, *, match: str | None, round: int | None
) -> dict[tuple[str, int, int], list[Modification]]:
    out: dict[tuple[str, int, int], list[Modification]] = defaultdict(list)
    for e in rec.entries("/modifications", match=match, round=round):
        mod = cast(Modification, e.record)
        out[(e.match, int(e.round or 0), mod.traj_id)].append(mod)
    return out


def _steps_in(mods: list[Modification], start: int, stop: int) -> int:
    """How many distinct steps of ``mods`` lie in ``[start, stop)``."""
    if not mods:
        return 0
    return len(np.unique(np.concatenate([m.steps_in(start, stop) for m in mods])))


# -- one demonstration ----------------------------------------------------------------------


class _Sightings:
    """Where one demonstration appears, by (match, round) in the order first seen: its
    demonstration, its modifications and the learner's decisions on it."""

    def __init__(self) -> None:
        self.keys: dict[tuple[str, int], None] = {}
        self.demos: dict[tuple[str, int], Any] = {}
        self.mods: dict[tuple[str, int], list[Modification]] = defaultdict(list)
        self.decs: dict[tuple[str, int], list[PartitionDecision]] = defaultdict(list)


def _sightings(
    rec: Recording, traj_id: int, *, match: str | None, round: int | None, learner: str
) -> _Sightings:
    """Every (match, round) in which demonstration ``traj_id`` was sent, modified or decided;
    a RecordingError if none."""
    seen = _Sightings()
    for e in rec.entries("/demos", match=match, round=round):
        if cast(Trajectory, e.record).id == traj_id:
            key = (e.match, int(e.round or 0))
            seen.keys.setdefault(key)
            seen.demos.setdefault(key, e.record)
    for (m, r, tid), lst in _modifications(rec, match=match, round=round).items():
        if tid == traj_id:
            seen.keys.setdefault((m, r))
            seen.mods[(m, r)].extend(lst)
    any_decision = False
    for d in rec.decisions(match=match, round=round, learner=learner):
        any_decision = True
        if d.traj_id == traj_id:
            seen.keys.setdefault((d.match, d.round))
            seen.decs[(d.match, d.round)].append(d)
    _check_stream(rec, learner, any_decision)
    if not seen.keys:
        where = (f" in match {match!r}" if match is not None else "") + (
            f" in round {round}" if round is not None else ""
        )
        raise RecordingError(f"{rec.path}: no demonstration with trajectory id {traj_id}{where}")
    return seen


def _clean_pool(rec: Recording, traj_id: int) -> tuple[dict[str, Any], dict[str, list[Trajectory]]]:
    """The clean original of ``traj_id`` by match, and T_C by match (for its check)."""
    pool: dict[str, Any] = {}
    trusted: dict[str, list[Trajectory]] = defaultdict(list)
    for e in rec.entries("/pool/clean"):
        if cast(Trajectory, e.record).id == traj_id:
            pool.setdefault(e.match, e.record)
        if e.role == "trusted":
            trusted[e.match].append(cast(Trajectory, e.record))
    return pool, trusted


def trajectory_story(
    rec: Recording,
    traj_id: int,
    *,
    round: int | None = None,
    match: str | None = None,
    learner: str = "",
) -> str:
    """Everything the recording knows about demonstration ``traj_id``: the demonstration, its
    modification (ground truth), the learner's decision on each partition against the
    thresholds (the refereed learner's, or those a sweep recorded for the variant
    ``learner``), and the round's outcome. One section per (match, round) it appears in."""
    seen = _sightings(rec, traj_id, match=match, round=round, learner=learner)
    outcomes = {(o.match, o.round): o for o in rec.rounds(match=match)}
    pool, trusted = _clean_pool(rec, traj_id)
    sections = []
    if len(seen.keys) > 1:
        sections.append(
            f"trajectory {traj_id} appears in {len(seen.keys)} (match, round) pairs; "
            "narrow with --match / --round"
        )
    config = rec.run_config() or {}
    # the demonstration-level check is the refereed learner's (a sweep's `defended`); the
    # variants recorded under a name (partition-rule, repair) decide without it
    check = None if learner else DemoCheck.of(config)
    for key in seen.keys:
        demo, decs, outcome = seen.demos.get(key), seen.decs.get(key, []), outcomes.get(key)
        clean = owner_of(pool, key[0])
        physics = transition_lines(owner_of(trusted, key[0]), demo, outcome, config, learner)
        lines = [f"== demonstration {traj_id}, match {_match_name(key[0])}, round {key[1]} =="]
        lines += _demo_lines(demo, clean)
        lines += _modification_lines(seen.mods.get(key, []))
        lines += _decision_lines(decs, seen.mods.get(key, []))
        if check is not None and outcome is not None and decs and math.isfinite(outcome.demo_thr):
            lines += check_lines(decs, outcome, check)
        lines += physics if decs else []
        lines.append(_outcome_line(outcome))
        story = "\n".join(lines)
        if config.get("memory") == "redecide" and decs:
            later = sorted(
                (o for (m, r), o in outcomes.items() if m == key[0] and r > key[1]),
                key=lambda o: o.round,
            )
            story += "\n" + redecided(decs, later, config)
        sections.append(story)
    return "\n\n".join(sections)


def _demo_lines(demo: Any, clean: Any) -> list[str]:
    """The demonstration as sent, and how it differs from its clean original (if recorded)."""
    if demo is None:
        lines = ["demo: not recorded on /demos"]
    else:
        end = "terminated" if demo.terminated else "cut by the time limit"
        lines = [
            f"demo: {len(demo)} steps, return {demo.ret:.2f}, seed {demo.seed}, "
            f"source {demo.source}, {end}"
        ]
    if clean is not None:
        line = f"clean original (pool): {len(clean)} steps, return {clean.ret:.2f}"
        if demo is not None and len(demo) == len(clean):
            acts = int(np.count_nonzero(demo.acts != clean.acts))
            states = int(np.count_nonzero(np.any(demo.obs != clean.obs, axis=1)))
            line += f"; the demo differs from it in actions: {acts}, states: {states}"
        lines.append(line)
    return lines


def _modification_lines(mods: list[Modification]) -> list[str]:
    """The ground truth: each modification and the steps it altered."""
    if not mods:
        return ["modification: none (the expert sent this demonstration unmodified)"]
    lines = []
    for mod in mods:
        lines.append(
            f"modification: attack {mod.attack}, sigma {mod.sigma:g}, {mod.n_steps} steps altered "
            f"of {mod.n_flips} flips asked, cost {mod.cost:g}"
        )
        rows = []
        for s, src, old, new in zip(
            mod.steps, mod.src_steps, mod.old_acts, mod.new_acts, strict=True
        ):
            copied = f"step {src}" if src >= 0 else "-"
            change = f"{old} -> {new}" if old != new else f"{old} (unchanged)"
            rows.append([s, copied, change])
        head = ["step", "state copied from", "action old -> new"]
        lines += ["  " + line for line in table(head, rows)] if rows else []
    return lines


def _decision_lines(decs: list[PartitionDecision], mods: list[Modification]) -> list[str]:
    """The learner's decision on each partition: its scores against the thresholds."""
    if not decs:
        return ["decisions: none recorded"]
    rows = []
    for d in sorted(decs, key=lambda d: d.partition):
        n_mod = _steps_in(mods, d.start, d.stop)
        rows.append(
            [
                d.partition,
                f"[{d.start}, {d.stop})",
                f"yes ({n_mod})" if n_mod else "no",
                f"{d.occupancy:.4g} {cmp(d.occupancy, d.o_thr)} {d.o_thr:.4g}",
                f"{d.frechet:.4g} {cmp(d.frechet, d.f_thr)} {d.f_thr:.4g}",
                d.verdict.value,
                f"{d.beta:g}",
            ]
        )
    header = ["part", "steps", "modified", "o vs o_thr", "f vs f_thr", "verdict", "beta"]
    n_rej = sum(not d.accepted for d in decs)
    return [
        "decisions:",
        *("  " + line for line in table(header, rows)),
        f"  {len(decs) - n_rej} of {len(decs)} partitions accepted, {n_rej} rejected",
    ]


def _outcome_line(outcome: Any) -> str:
    if outcome is None:
        return "round outcome: not recorded"
    return (
        f"round outcome: winner {outcome.winner}; sigma {outcome.sigma:g}, o_thr "
        f"{outcome.o_thr:g}, f_thr {outcome.f_thr:g}; {outcome.n_demos} demos, "
        f"{outcome.n_modified} modified, {outcome.n_modified_accepted} modified accepted; "
        f"mean reward {outcome.mean_reward:.2f}"
    )


# -- detection ------------------------------------------------------------------------------


@dataclasses.dataclass
class DetectionReport:
    per_round: dict[tuple[str, int], Confusion]
    per_match: dict[str, Confusion]
    overall: Confusion

    def text(self) -> str:
        def pct(v: float | None) -> str:
            return "n/a" if v is None else f"{v:.3f}"

        def row(m: str, r: str, c: Confusion) -> list[str]:
            counts = (c.modified_rejected, c.modified_accepted, c.clean_rejected, c.clean_accepted)
            return [m, r, *map(str, counts), pct(c.precision), pct(c.recall)]

        rows: list[list[str]] = []
        for m, conf in self.per_match.items():
            for (mm, r), c in self.per_round.items():
                if mm == m:
                    rows.append(row(_match_name(m), str(r), c))
            rows.append(row(_match_name(m), "all", conf))
        if len(self.per_match) != 1:
            rows.append(row("all", "all", self.overall))
        header = [
            *("match", "round", "mod rejected", "mod accepted"),
            *("clean rejected", "clean accepted", "precision", "recall"),
        ]
        lines = [
            f"detection of modified partitions ({self.overall.total} decisions; positive = "
            "rejected; precision = mod rejected / rejected, recall = mod rejected / modified)"
        ]
        lines += table(header, rows)
        return "\n".join(lines)


def decision_rows(
    rec: Recording,
    *,
    match: str | None = None,
    round: int | None = None,
    learner: str = "",
) -> list[dict[str, Any]]:
    """One dict per decision (columns :data:`EXPORT_COLUMNS`), in write order: the refereed
    decisions, or those a sweep recorded for the variant ``learner``."""
    mods = _modifications(rec, match=match, round=round)
    rows = []
    for d in rec.decisions(match=match, round=round, learner=learner):
        lst = mods.get((d.match, d.round, d.traj_id), [])
        n_mod = _steps_in(lst, d.start, d.stop)
        rows.append(
            {
                "match": d.match,
                "round": d.round,
                "traj_id": d.traj_id,
                "partition": d.partition,
                "start": d.start,
                "stop": d.stop,
                "occupancy": d.occupancy,
                "frechet": d.frechet,
                "o_thr": d.o_thr,
                "f_thr": d.f_thr,
                "verdict": d.verdict.value,
                "beta": d.beta,
                "accepted": d.accepted,
                "modified": n_mod > 0,
                "modified_steps": n_mod,
                "attack": ",".join(dict.fromkeys(m.attack for m in lst)),
            }
        )
    _check_stream(rec, learner, bool(rows))
    return rows


def detection(
    rec: Recording, *, match: str | None = None, round: int | None = None, learner: str = ""
) -> DetectionReport:
    """Confusion matrices per (match, round), per match and overall, of the refereed
    decisions or of those a sweep recorded for the variant ``learner``."""
    per_round: dict[tuple[str, int], Confusion] = {}
    per_match: dict[str, Confusion] = {}
    overall = Confusion()
    for row in decision_rows(rec, match=match, round=round, learner=learner):
        c = Confusion()
        c.add(row["modified"], row["accepted"])
        per_round.setdefault((row["match"], row["round"]), Confusion()).__iadd__(c)
        per_match.setdefault(row["match"], Confusion()).__iadd__(c)
        overall += c
    return DetectionReport(per_round=per_round, per_match=per_match, overall=overall)


# -- export ---------------------------------------------------------------------------------


def export_decisions(
    rec: Recording,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    match: str | None = None,
    round: int | None = None,
    learner: str = "",
) -> int:
    """Write :func:`decision_rows` to ``path``: Parquet when the suffix is ``.parquet``
    (needs pyarrow), CSV otherwise. Returns the number of rows."""
    out = Path(path)
    parquet = out.suffix.lower() == ".parquet"
    if parquet and importlib.util.find_spec("pyarrow") is None:
        raise RecordingError(f"{out}: writing Parquet needs pyarrow; use a .csv file instead")
    rows = decision_rows(rec, match=match, round=round, learner=learner)
    if parquet:
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrow = pa.Table.from_pylist(rows, schema=_arrow_schema(pa))
        with atomic_output(out, overwrite=overwrite) as fh:
            pq.write_table(arrow, fh)
    else:
        with atomic_output(out, overwrite=overwrite, mode="w") as fh:
            w = csv.DictWriter(fh, fieldnames=list(EXPORT_COLUMNS), lineterminator="\n")
            w.writeheader()
            for row in rows:
                w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return len(rows)


def _arrow_schema(pa: Any) -> Any:
    types = {
        "match": pa.string(),
        "verdict": pa.string(),
        "attack": pa.string(),
        "accepted": pa.bool_(),
        "modified": pa.bool_(),
        **{
            k: pa.int64()
            for k in ("round", "traj_id", "partition", "start", "stop", "modified_steps")
        },
        **{k: pa.float64() for k in ("occupancy", "frechet", "o_thr", "f_thr", "beta")},
    }
    return pa.schema([(c, types[c]) for c in EXPORT_COLUMNS])
