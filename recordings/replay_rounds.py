"""What a replay draws, read from a recording and grouped per (match, round), with its log lines."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from collections import defaultdict
from collections.abc import Iterable

import numpy as np

from components.types import Modification, PartitionDecision, RoundOutcome, Trajectory
from recordings.records import EvalEpisode

__all__ = [
    "ReplayRound",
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
