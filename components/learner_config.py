"""The parameters of Algorithm 1, the learner (:class:`LearnerConfig`)."""

from __future__ import annotations

import dataclasses
import math

__all__ = [
    "MEMORIES",
    "PARTITION_INITS",
    "LearnerConfig",
    "check_demo_max_rejected",
    "check_partition_init",
]

MEMORIES = ("aggregate", "redecide")
"""How a learner carries demonstrations across the rounds of a game (LearnerConfig.memory)."""
PARTITION_INITS = ("trusted", "pooled")
"""Where a full fit of the partition policies starts (LearnerConfig.partition_init)."""


def check_partition_init(name: str) -> None:
    """``name`` must be one of :data:`PARTITION_INITS`."""
    if name not in PARTITION_INITS:
        raise ValueError(
            f"partition_init must be one of {', '.join(PARTITION_INITS)}, got {name!r}"
        )


def check_demo_max_rejected(count: int | None, n_partitions: int) -> None:
    """``count`` must be None or in ``[0, n_partitions)`` (a count of N could never be
    exceeded)."""
    if count is not None and not (0 <= int(count) < int(n_partitions)):
        raise ValueError(
            f"demo_max_rejected must be in [0, {int(n_partitions)}) or none, got {count!r}"
        )


@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """Parameters of Algorithm 1."""

    n_partitions: int = 5
    """N, the number of equal partitions per trajectory."""
    beta_hi: float = 1.0
    """Weight of a partition accepted on both distances."""
    beta_mid: float = 0.25
    """Weight of a partition accepted on one distance."""
    threshold_quantile: float = 0.75
    """Quantile of clean leave-one-out distances used for the default thresholds."""
    n_bins: int = 3
    """Quantile bins per continuous state dimension of the occupancy grid."""
    action_weight: float = 6.0
    """lambda: weight of the action features in the Fréchet ground metric."""
    action_window: int = 10
    """Steps over which the action one-hot is averaged for the Fréchet curve (1: raw)."""
    occupancy_dims: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7)
    """State dimensions of the occupancy grid (its cells are state cells x actions)."""
    smoothing: float = 1.0
    """Pseudo-count pulling pi_C(a | cell) towards the partition's clean action mix."""
    cells: str = "tree"
    """Discretisation of the state space: ``tree`` (leaves of a CART tree fitted on T_C's
    state -> action) or ``grid`` (quantile grid fitted on T_C's states)."""
    tree_depth: int = 10
    """Maximum depth of the cell tree."""
    tree_min_leaf: int = 5
    """Minimum clean states per leaf of the cell tree."""
    folds: int = 5
    """Folds of T_C for the clean (held-out) occupancy scores behind the default thresholds."""
    demo_quantile: float | None = 0.9
    """Quantile of T_C's held-out demonstration-level occupancy (the mean o over a
    trajectory's partitions) above which a demonstration is rejected whole under the
    default thresholds (None: no demonstration-level check)."""
    demo_max_rejected: int | None = None
    """Part of the demonstration-level check (made with the default thresholds, or whenever
    a demonstration-level threshold is given, as in every round of a game): a demonstration
    of which Algorithm 1's per-partition rule rejects more than this many partitions is
    rejected whole (None: no such count). 1 follows the paper's footnote 2, a modification
    inside one partition: a demonstration with two partitions out of line is taken as
    modified beyond one, not as a clean one with one bad part."""
    epochs: int = 15
    """Behaviour-cloning epochs per update."""
    memory: str = "aggregate"
    """Across the rounds of a game: ``aggregate`` keeps every partition accepted in any
    round for good; ``redecide`` keeps every demonstration received with its scores and,
    each round, decides all of them again under that round's thresholds, so that data a
    stricter round rejects stops counting (see :meth:`DefendedLearner.play`)."""
    warm_updates: int = 0
    """``redecide`` only: gradient steps of each refit (the Pi_i together as one stacked
    model; the selector at least one pass over its data): from the previous round's
    weights when the data only grew, from T_C's base when data was dropped (0: every
    refit a full fit from the base, ``epochs`` / ``min_updates``)."""
    partition_init: str = "trusted"
    """Where a full fit of the partition policies Pi_i starts: ``trusted`` (Algorithm 1:
    T_C's own policies from a fresh initialisation, every later full fit from T_C's policy
    of its partition) or ``pooled`` (every full fit, T_C's included, from one policy
    fitted first on T_C's trajectories whole, so that a partition with few demonstrations
    starts from the whole task; fitted once per learner, and from trusted data only, so
    that accepted data never leaves its partition). The budget-bound refits of
    ``warm_updates`` are unchanged."""
    transitions: bool = False
    """Also reject whole every demonstration whose steps T_C's physics cannot explain (the
    transition check, :mod:`components.transitions`, fitted on T_C), wherever the
    demonstration-level check applies: not under explicit thresholds alone (Algorithm 1's
    per-partition rule) nor under a move with an infinite occupancy threshold (accept-all)."""
    hidden: tuple[int, ...] = (64, 64)
    min_updates: int = 600
    """At least this many gradient steps per policy fit (small partitions get more epochs)."""

    def __post_init__(self) -> None:
        if int(self.n_partitions) < 1:
            raise ValueError(f"n_partitions must be >= 1, got {self.n_partitions!r}")
        for name in ("beta_hi", "beta_mid", "action_weight"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)!r}")
        if not (0.0 < float(self.threshold_quantile) <= 1.0):
            raise ValueError(
                f"threshold_quantile must be in (0, 1], got {self.threshold_quantile!r}"
            )
        if self.demo_quantile is not None and not (0.0 < float(self.demo_quantile) <= 1.0):
            raise ValueError(f"demo_quantile must be in (0, 1] or None, got {self.demo_quantile!r}")
        check_demo_max_rejected(self.demo_max_rejected, self.n_partitions)
        if int(self.n_bins) < 1:
            raise ValueError(f"n_bins must be >= 1, got {self.n_bins!r}")
        if int(self.epochs) < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs!r}")
        if self.memory not in MEMORIES:
            raise ValueError(f"memory must be one of {', '.join(MEMORIES)}, got {self.memory!r}")
        check_partition_init(self.partition_init)
        if int(self.warm_updates) < 0:
            raise ValueError(f"warm_updates must be >= 0, got {self.warm_updates!r}")
