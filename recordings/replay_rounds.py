"""What a replay draws, read from a recording and grouped per (match, round), with its log lines."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from collections import defaultdict
from collections.abc import Iterable
from typing import Any

import numpy as np

from components.types import Modification, PartitionDecision, RoundOutcome, Trajectory
from recordings.records import EvalEpisode

__all__ = [
    "ReplayRound",
    "collect_rounds",
    "decision_line",
    "entity_part",
    "finite",
    "fmt",
    "match_parts",
    "modified_steps",
    "outcome_line",
]

_SAFE = re.compile(r"[^A-Za-z0-9_.\-]+")


def entity_part(text: str) -> str:
    """A readable entity-path part for an id: anything but ``A-Za-z0-9_.-`` becomes ``_``.

    ``sweep/seed=0/attack=reward-gradient/sigma=0.3`` -> ``sweep_seed_0_attack_reward-gradient_sigma_0.3``;
    the empty match id (outside a tournament) becomes ``_``."""
    part = _SAFE.sub("_", str(text)).strip(".")
    return part or "_"


def match_parts(matches: Iterable[str]) -> dict[str, str]:
    """Entity part per match id; ids that sanitise to the same part get a short hash suffix."""
    ids = sorted(set(matches))
    parts = {m: entity_part(m) for m in ids}
    seen: defaultdict[str, list[str]] = defaultdict(list)
    for m, p in parts.items():
        seen[p].append(m)
    for p, group in seen.items():
        if len(group) > 1:
            for m in group:
                parts[m] = f"{p}~{hashlib.sha1(m.encode()).hexdigest()[:6]}"
    return parts


def fmt(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.3g}"


def finite(x: float) -> bool:
    return math.isfinite(x)


@dataclasses.dataclass
class ReplayRound:
    """Everything of one (match, round) that the replay draws."""

    match: str
    round: int
    demos: list[Trajectory] = dataclasses.field(default_factory=list)
    mods: dict[int, Modification] = dataclasses.field(default_factory=dict)
    decisions: defaultdict[int, list[PartitionDecision]] = dataclasses.field(
        default_factory=lambda: defaultdict(list)
    )
    outcome: RoundOutcome | None = None
    episodes: list[EvalEpisode] = dataclasses.field(default_factory=list)

    @property
    def n_records(self) -> int:
        return len(self.demos) + len(self.episodes)


def collect_rounds(
    rec: Any, *, match: str | None, round: int | None, trajectory: int | None
) -> dict[tuple[str, int], ReplayRound]:
    rounds: dict[tuple[str, int], ReplayRound] = {}

    def slot(m: str, r: int) -> ReplayRound:
        key = (m, int(r))
        if key not in rounds:
            rounds[key] = ReplayRound(m, int(r))
        return rounds[key]

    for e in rec.entries("/demos", match=match, round=round):
        if trajectory is None or e.record.id == trajectory:
            slot(e.match, e.round).demos.append(e.record)
    for e in rec.entries("/modifications", match=match, round=round):
        if trajectory is None or e.record.traj_id == trajectory:
            slot(e.match, e.round).mods[e.record.traj_id] = e.record
    for d in rec.decisions(match=match, round=round):
        if trajectory is None or d.traj_id == trajectory:
            slot(d.match, d.round).decisions[d.traj_id].append(d)
    selected = set(rounds) if trajectory is not None else None
    for out in rec.rounds(match=match):
        if round is not None and out.round != round:
            continue
        if selected is None or (out.match, out.round) in selected:
            slot(out.match, out.round).outcome = out
    for ep in rec.eval_episodes(match=match, round=round):
        if selected is None or (ep.match, ep.round) in selected:
            slot(ep.match, ep.round).episodes.append(ep)
    for r in rounds.values():
        for decs in r.decisions.values():
            decs.sort(key=lambda d: d.partition)
    return dict(sorted(rounds.items()))


def modified_steps(mod: Modification | None, start: int, stop: int) -> np.ndarray:
    """The modified steps in ``[start, stop)`` (none without a modification)."""
    return np.zeros(0, np.int64) if mod is None else mod.steps_in(start, stop)


def decision_line(dec: PartitionDecision, modified: bool) -> str:
    """One line of the decision log, readable on its own."""
    where = (
        f"match {dec.match or '-'} round {dec.round} demo {dec.traj_id} partition {dec.partition}"
    )
    return (
        f"{where}: o={fmt(dec.occupancy)} (thr {fmt(dec.o_thr)}) "
        f"f={fmt(dec.frechet)} (thr {fmt(dec.f_thr)}) -> {dec.verdict.value} "
        f"[{'modified' if modified else 'clean'}] steps {dec.start}-{dec.stop - 1}, "
        f"beta={fmt(dec.beta)}"
    )


def outcome_line(out: RoundOutcome) -> str:
    return (
        f"match {out.match or '-'} round {out.round}: {out.winner} wins; sigma_adv="
        f"{fmt(out.sigma)}, o_Thr={fmt(out.o_thr)}, f_Thr={fmt(out.f_thr)}, "
        f"{out.n_modified}/{out.n_demos} demos modified, {out.n_modified_accepted} of them "
        f"accepted, mean reward {fmt(out.mean_reward)}"
    )
