"""The referee's rule: who wins a round.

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

The referee is the only party, besides the recorder, that sees the ground truth.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from components.types import Modification, PartitionDecision, Trajectory

__all__ = ["Verdict", "partition_is_modified", "referee"]


@dataclasses.dataclass(frozen=True)
class Verdict:
    winner: str
    n_modified: int
    n_modified_accepted: int


def partition_is_modified(dec: PartitionDecision, mod: Modification | None) -> bool:
    if mod is None or mod.n_steps == 0:
        return False
    s = np.asarray(mod.steps)
    return bool(np.any((s >= dec.start) & (s < dec.stop)))


def referee(demos: Sequence[Trajectory], mods: Sequence[Modification],
            decisions: Sequence[PartitionDecision]) -> Verdict:
    by_id = {m.traj_id: m for m in mods}
    n_mod = len(by_id)
    if n_mod == 0:
        return Verdict("learner", 0, 0)
    if not decisions:
        accepted = n_mod
    else:
        hit: set[int] = set()
        for d in decisions:
            m = by_id.get(d.traj_id)
            if m is not None and d.accepted and partition_is_modified(d, m):
                hit.add(d.traj_id)
        accepted = len(hit)
    return Verdict("expert" if accepted * 2 > n_mod else "learner", n_mod, accepted)
