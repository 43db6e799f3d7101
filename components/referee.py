"""The referee: who wins a round, and the ground truth of each partition.

Definitions
    - A partition is *modified* when at least one step the adversary altered
      (``Modification.steps``) lies in it.
    - A modified demonstration is *accepted* when the learner accepted (with beta_hi or
      beta_mid) at least one of its modified partitions: it then learns from poisoned
      steps. Its clean partitions do not count either way.
    - The expert wins the round when the learner accepted a strict majority of the
      modified demonstrations (more than half); otherwise the learner wins.
    - sigma = 0 (nothing modified): there is nothing to accept and the learner wins.
    - A learner without a filter (no decisions) accepts everything.

The referee is the only party, besides the recorder, that sees the ground truth: besides
the round's winner it says which partitions are modified (:func:`partition_modified`)
and decides for the sweep's oracle (:func:`oracle_decisions`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from components.learner_config import LearnerConfig
from components.scoring import unscored_decisions
from components.types import Modification, PartitionDecision, Trajectory, Verdict

__all__ = [
    "RoundWinner",
    "oracle_decisions",
    "partition_is_modified",
    "partition_modified",
    "referee",
]


@dataclasses.dataclass(frozen=True)
class RoundWinner:
    """Who won a round, and the counts the referee decided it on."""

    winner: str
    n_modified: int
    n_modified_accepted: int


def partition_is_modified(dec: PartitionDecision, mod: Modification | None) -> bool:
    """Whether a step of ``mod`` lies in the partition of ``dec`` (False without a ``mod``)."""
    return mod is not None and len(mod.steps_in(dec.start, dec.stop)) > 0


def referee(
    demos: Sequence[Trajectory],
    mods: Sequence[Modification],
    decisions: Sequence[PartitionDecision],
) -> RoundWinner:
    by_id = {m.traj_id: m for m in mods}
    n_mod = len(by_id)
    if n_mod == 0:
        return RoundWinner("learner", 0, 0)
    if not decisions:
        accepted = n_mod
    else:
        hit: set[int] = set()
        for d in decisions:
            m = by_id.get(d.traj_id)
            if m is not None and d.accepted and partition_is_modified(d, m):
                hit.add(d.traj_id)
        accepted = len(hit)
    return RoundWinner("expert" if accepted * 2 > n_mod else "learner", n_mod, accepted)


def partition_modified(
    decisions: Sequence[PartitionDecision], mods: Sequence[Modification]
) -> np.ndarray:
    """Ground truth per decision: does the partition contain a modified step? (referee only)"""
    by_id = {m.traj_id: m for m in mods}
    return np.array([partition_is_modified(d, by_id.get(d.traj_id)) for d in decisions], bool)


def oracle_decisions(
    demos: Sequence[Trajectory], mods: Sequence[Modification], cfg: LearnerConfig
) -> list[PartitionDecision]:
    """The oracle's decisions, from the ground truth (so made by the referee, never by a
    learner): every partition holding a modified step rejected, every other accepted with
    beta_hi."""
    decisions = unscored_decisions(demos, cfg)
    truth = partition_modified(decisions, mods)
    return [
        dataclasses.replace(
            d,
            verdict=Verdict.REJECT if bad else Verdict.ACCEPT_HI,
            beta=0.0 if bad else cfg.beta_hi,
        )
        for d, bad in zip(decisions, truth, strict=True)
    ]
