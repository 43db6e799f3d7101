"""The learner's rules as the audit replays them on a recording: the demonstration-level
check and its count of rejected partitions, the transition check fitted again on the
recorded T_C, and a re-deciding learner's verdicts in later rounds. Every verdict shown
follows from the recorded scores and thresholds and the run's configuration."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from components.types import PartitionDecision, Trajectory, Verdict
from recordings.errors import RecordingError

__all__ = ["DemoCheck", "check_lines", "cmp", "owner_of", "redecided", "table", "transition_lines"]


def table(header: list[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    rows = [list(map(str, r)) for r in rows]
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return [fmt.format(*header).rstrip(), *(fmt.format(*r).rstrip() for r in rows)]


def cmp(value: float, thr: float) -> str:
    if value < thr:
        return "<"
    if value > thr:
        return ">"
    return "=" if value == thr else "?"


def redecided(decs: list[PartitionDecision], later: list[Any], config: dict[str, Any]) -> str:
    """A re-deciding learner decides every demonstration it holds again each round: the
    verdicts of ``decs``' partitions under each later round's recorded thresholds (the
    recorded scores and the same rule: every such verdict follows from the recording)."""
    from components.scoring import decide_demonstration  # the learner's rule (imports its kernels)

    if not later:
        return "later rounds: none recorded (the learner re-decides it in every later round)"
    decs = sorted(decs, key=lambda d: d.partition)
    occ = np.array([d.occupancy for d in decs])
    fre = np.array([d.frechet for d in decs])
    mean_o = float(np.mean(occ))
    check = DemoCheck.of(config)
    rows = []
    for o in later:
        rule = decide_demonstration(
            *(occ, fre, o.o_thr, o.f_thr, o.demo_thr, check.beta_hi, check.beta_mid),
            max_rejected=check.max_rejected,
        )
        rows.append(
            [
                o.round,
                f"{o.o_thr:.4g}",
                f"{o.f_thr:.4g}",
                f"{o.demo_thr:.4g}",
                " ".join(v.value for v, _ in rule),
            ]
        )
    lines = [f"re-decided in later rounds (demonstration mean o {mean_o:.4g}):"]
    header = ["round", "o_thr", "f_thr", "demo_thr", "verdict per partition"]
    lines += ["  " + line for line in table(header, rows)]
    return "\n".join(lines)


def transition_lines(
    trusted: Sequence[Trajectory] | None,
    demo: Any,
    outcome: Any,
    config: dict[str, Any],
    learner: str | None,
) -> list[str]:
    """The transition check of a learner that has one (a tournament's with ``transitions``,
    a sweep's ``robust`` variant), fitted again on the recorded T_C (``trusted``, of the
    demo's match): the demonstration's share of steps the physics of T_C cannot explain
    against the check's threshold. None under a move that accepts everything (the check is
    off there)."""
    if demo is None or outcome is None or not math.isfinite(outcome.o_thr):
        return []
    if not (config.get("transitions") is True or learner == "robust"):
        return []
    if not trusted or len(trusted) < 2:
        return ["  transition check: T_C is not in the recording, so it cannot be shown"]
    from components.transitions import TransitionCheck  # the learner's check

    check = TransitionCheck.fit(trusted)
    share = float(check.anomalies(demo).mean())
    over = share > check.threshold
    return [
        f"  transition check: {share:.1%} of its steps are not explained by T_C's physics, "
        f"{'more than' if over else 'at most'} the threshold {check.threshold:.1%}"
        + (" (rejected whole)" if over else "")
    ]


def owner_of(pool: dict[str, Any], match: str) -> Any:
    """What the recording holds for a demo's match (its clean original, its T_C): same match id, else the longest match id that
    prefixes it (e.g. a per-seed pool ``sweep/seed=0`` for ``sweep/seed=0/attack=...``),
    else a run-wide pool (''), else the only candidate."""
    if match in pool:
        return pool[match]
    prefixes = [m for m in pool if m and match.startswith(m)]
    if prefixes:
        return pool[max(prefixes, key=len)]
    if "" in pool:
        return pool[""]
    return next(iter(pool.values())) if len(pool) == 1 else None


@dataclasses.dataclass(frozen=True)
class DemoCheck:
    """What a run's demonstration-level check needs besides the recorded thresholds: the
    rule's betas and the count of rejected partitions (``demo_max_rejected``; None: none)."""

    beta_hi: float
    beta_mid: float
    max_rejected: int | None

    @classmethod
    def of(cls, config: dict[str, Any]) -> DemoCheck:
        count = config.get("demo_max_rejected")
        try:
            return cls(
                float(config.get("beta_hi", 1.0)),
                float(config.get("beta_mid", 0.25)),
                None if count is None else int(count),
            )
        except (TypeError, ValueError, OverflowError):  # e.g. a string, or infinity
            shown = {
                k: config[k] for k in ("beta_hi", "beta_mid", "demo_max_rejected") if k in config
            }
            raise RecordingError(
                f"the run configuration's beta_hi, beta_mid and demo_max_rejected must be "
                f"numbers (demo_max_rejected a whole one), got {shown}"
            ) from None


def check_lines(decs: list[PartitionDecision], outcome: Any, check: DemoCheck) -> list[str]:
    """The demonstration-level check of ``decs`` (one demonstration's partitions) under the
    round's thresholds: its mean o against demo_thr and, when the run counts them, how many
    partitions Algorithm 1's rule rejects on the recorded scores."""
    from components.scoring import decide  # the learner's rule

    mean_o = float(np.mean([d.occupancy for d in decs]))
    whole = mean_o >= outcome.demo_thr
    lines = [
        f"  demonstration-level check: mean o {mean_o:.4g} {cmp(mean_o, outcome.demo_thr)} "
        f"demo_thr {outcome.demo_thr:.4g}" + (" (rejected whole)" if whole else "")
    ]
    if check.max_rejected is not None:
        n = sum(
            decide(d.occupancy, d.frechet, d.o_thr, d.f_thr, check.beta_hi, check.beta_mid)[0]
            is Verdict.REJECT
            for d in decs
        )
        over = n > check.max_rejected
        lines.append(
            f"  count of rejected partitions: Algorithm 1's rule rejects {n} of {len(decs)}, "
            f"{'more than' if over else 'at most'} demo_max_rejected {check.max_rejected}"
            + (" (rejected whole)" if over and not whole else "")
        )
    return lines
