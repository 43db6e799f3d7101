"""Partition repair: keep the clean partitions of a modified demonstration, reject the rest.

Algorithm 1's per-partition rule compares each partition with T_C alone, and a handful of
trusted trajectories is too little to tell a 40-step window of wrong actions from the
spread of clean partitions (see the README's partition-repair table). The demonstrations
themselves are mostly clean, though: under a localized attack even a modified
demonstration is clean outside one window. The ``repair`` learner variant uses that:

1. The demonstration-level check (T_C's held-out mean occupancy, as the ``defended``
   learner uses it) picks the demonstrations that look clean as a whole.
2. A reference policy R is fitted by behaviour cloning on them, and every partition of
   every demonstration is scored by its *disagreement* with R: the fraction of its steps
   whose action is not R's. T_C's partitions, which R never saw, are scored the same way;
   the ``quantiles[0]`` quantile of their scores is the threshold, and the partitions at
   or under it are kept.
3. R is fitted again on the kept partitions only (every demonstration, including those
   the first step rejected whole, can contribute its clean partitions) and the scoring of
   step 2 is repeated, with ``quantiles[1]``; the partitions under that threshold are
   accepted with beta_hi, the others rejected.

Every threshold comes from T_C's held-out scores, never from the ground truth; R is a
function of the demonstrations, T_C and the seed alone. When no demonstration is kept at a
step, R is fitted on T_C itself (its own scores are then in-sample and low: the thresholds
err towards rejecting).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from components.learner_config import LearnerConfig
from components.policies import MLPPolicy, stack_transitions
from components.scoring import PartitionScorer, unscored_decisions
from components.training import train_bc
from components.types import PartitionDecision, Trajectory, Verdict, partition_bounds

__all__ = [
    "REPAIR_QUANTILES",
    "RepairTrace",
    "disagreement",
    "reference_policy",
    "repair_decisions",
]

REPAIR_QUANTILES: tuple[float, ...] = (0.9, 0.95)
"""Quantiles of T_C's held-out disagreement used as the thresholds of the successive
reference fits (chosen on the sweep's development seeds 0-2; see harness.seeds)."""


@dataclasses.dataclass(frozen=True)
class RepairTrace:
    """What each step of :func:`repair_decisions` saw (for reports and tests)."""

    passed_demo_check: np.ndarray
    """bool (D,): demonstrations under the demonstration-level threshold."""
    scores: list[np.ndarray]
    """Per reference fit, (D, N) disagreement of every partition with R."""
    thresholds: list[float]
    """Per reference fit, the threshold from T_C's held-out disagreement."""
    kept: list[np.ndarray]
    """Per reference fit, bool (D, N): the partitions at or under its threshold."""


def disagreement(policy, trajs: Sequence[Trajectory], n_partitions: int) -> np.ndarray:
    """(len(trajs), N): per partition, the fraction of its steps whose action differs
    from ``policy``'s action at the step's state."""
    out = np.zeros((len(trajs), n_partitions))
    for k, t in enumerate(trajs):
        wrong = np.asarray(policy.predict(t.obs[:-1])) != np.asarray(t.acts)
        b = partition_bounds(len(t), n_partitions)
        for i in range(n_partitions):
            out[k, i] = wrong[b[i] : b[i + 1]].mean()
    return out


def reference_policy(
    demos: Sequence[Trajectory],
    keep: np.ndarray,
    trusted: Sequence[Trajectory],
    cfg: LearnerConfig,
    seed: int,
) -> MLPPolicy:
    """R: behaviour cloning on the kept partitions of ``demos`` (T_C when none is kept)."""
    n = cfg.n_partitions
    obs, acts = [], []
    for k, t in enumerate(demos):
        b = partition_bounds(len(t), n)
        for i in np.flatnonzero(keep[k]):
            obs.append(np.asarray(t.obs[b[i] : b[i + 1]]))
            acts.append(np.asarray(t.acts[b[i] : b[i + 1]]))
    if obs:
        x, y = np.concatenate(obs), np.concatenate(acts)
    else:
        x, y, _ = stack_transitions(trusted)
    return train_bc(
        x,
        y,
        seed=seed,
        epochs=cfg.epochs,
        hidden=cfg.hidden,
        min_updates=cfg.min_updates,
        name="repair-reference",
    )


def repair_decisions(
    demos: Sequence[Trajectory],
    scorer: PartitionScorer,
    cfg: LearnerConfig,
    *,
    seed: int,
    quantiles: Sequence[float] = REPAIR_QUANTILES,
    round: int = 0,
    match: str = "",
) -> tuple[list[PartitionDecision], RepairTrace]:
    """Accept (beta_hi) or reject every partition of ``demos`` by their disagreement with
    reference policies fitted on the demonstrations themselves (see the module docstring).

    ``scorer`` is the learner's (its T_C, its demonstration-level threshold). The decisions
    carry no o / f (NaN, thresholds inf: they are not Algorithm 1's rule)."""
    if not quantiles:
        raise ValueError("need at least one quantile")
    for q in quantiles:
        if not 0.0 <= float(q) <= 1.0:
            raise ValueError(f"quantiles must be in [0, 1], got {q!r}")
    n = cfg.n_partitions
    trusted = scorer.trusted
    decisions = unscored_decisions(demos, cfg, round=round, match=match)
    if not demos:
        return decisions, RepairTrace(np.zeros(0, bool), [], [], [])
    o, _ = scorer.score(demos)
    passed = o.mean(axis=1) < scorer.clean_demo_threshold()
    keep = np.repeat(passed[:, None], n, axis=1)
    scores, thresholds, kept = [], [], []
    for step, q in enumerate(quantiles):
        ref = reference_policy(demos, keep, trusted, cfg, seed=int(seed) * 101 + 53 + step)
        c = disagreement(ref, demos, n)
        thr = float(np.quantile(disagreement(ref, trusted, n), float(q)))
        keep = c <= thr
        scores.append(c)
        thresholds.append(thr)
        kept.append(keep)
    flat = keep.reshape(-1)
    out = [
        d if ok else dataclasses.replace(d, verdict=Verdict.REJECT, beta=0.0)
        for d, ok in zip(decisions, flat, strict=True)
    ]
    return out, RepairTrace(passed, scores, thresholds, kept)
