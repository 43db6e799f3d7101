"""Algorithm 1's filter: partitions, their distances to the clean partitions, the decision rule.

Partitions
    A trajectory of T steps is cut into N equal partitions of steps
    ``[floor(i T / N), floor((i + 1) T / N))``; partition i of a demonstration is compared
    with partition i of every trajectory of the trusted clean set T_C. N larger than the
    shortest trajectory is an error (a partition would be empty).

Distances (see :mod:`components.frechet` and :mod:`components.occupancy`)
    Both distances see the state *and* the action of each step, since an adversary may
    change either. States are standardised with the mean and standard deviation of T_C
    (never of the demonstrations).

    - o, the occupancy distance: total variation between the partition's state-action
      visitation and the visitation the clean policy pi_C(a | cell), estimated from T_C,i,
      would produce on the same state cells (:func:`components.occupancy.occupancy_distance`).
      The cells are the leaves of a CART tree fitted on T_C's state -> action
      (``cells="tree"``, the default) or a quantile grid fitted on T_C's states
      (``cells="grid"``); see :mod:`components.occupancy`.
    - f, the average discrete Fréchet distance between the partition's curve and each
      curve of T_C,i, where a step is the point [standardised state, lambda * onehot(a)].

Decision (Algorithm 1)
    accept with beta_hi when o < o_Thr and f < f_Thr; with beta_mid when exactly one
    holds; reject otherwise. Default thresholds are quantiles of the same distances of
    T_C's own partitions, each scored leave-one-out against the rest of T_C
    (:meth:`PartitionScorer.clean_thresholds`): with quantile q (default 0.75), about a
    fraction 1 - q of clean partitions would fall above a threshold.

    Demonstration-level check (default thresholds only): a demonstration whose
    demonstration-level occupancy (the mean o of its partitions) is at or above the
    ``demo_quantile`` quantile (default 0.9) of the same statistic of T_C's held-out
    trajectories (:meth:`PartitionScorer.clean_demo_threshold`) is rejected whole, every
    partition getting REJECT. A single partition's o rests on ~40 steps and a pi_C fitted
    on a handful of trajectories, so clean and modified partitions overlap; averaged over a
    whole demonstration the overlap nearly vanishes (AUC 0.99 vs 0.88-0.96 per partition on
    the default sweep). With ``demo_max_rejected`` set, so is a demonstration of which the
    per-partition rule rejects more than that many partitions: the paper's footnote 2 has a
    modification stay inside one partition, so that a demonstration with two partitions out
    of line is not a clean demonstration with one bad part. Explicit thresholds
    (``filter(demos, o_thr, f_thr)``) skip this check, meaning exactly Algorithm 1's
    per-partition rule, unless a ``demo_thr`` is given too (the game's learner moves scale
    all three thresholds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from components.frechet import average_frechet_packed, pack, pairwise_frechet
from components.learner_config import LearnerConfig
from components.occupancy import (
    ActionTree,
    OccupancyGrid,
    cell_counts,
    occupancy_distance,
    policy_table,
    visitation_distance,
)
from components.types import N_ACTIONS, PartitionDecision, Trajectory, Verdict, partition_bounds

__all__ = [
    "PartitionScorer",
    "check_threshold",
    "decide",
    "decide_demonstration",
    "unscored_decisions",
]


def check_threshold(name: str, value: float) -> float:
    v = float(value)
    if not (v >= 0) or math.isnan(v):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def _check_partitions(trajs: Sequence[Trajectory], n: int) -> None:
    if not trajs:
        return
    shortest = min(len(t) for t in trajs)
    if n > shortest:
        raise ValueError(f"N = {n} partitions exceeds the shortest trajectory ({shortest} steps)")


def decide(
    o: float, f: float, o_thr: float, f_thr: float, beta_hi: float, beta_mid: float
) -> tuple[Verdict, float]:
    """Algorithm 1's rule for one partition."""
    below_o, below_f = o < o_thr, f < f_thr
    if below_o and below_f:
        return Verdict.ACCEPT_HI, beta_hi
    if below_o or below_f:
        return Verdict.ACCEPT_MID, beta_mid
    return Verdict.REJECT, 0.0


def decide_demonstration(
    o: np.ndarray,
    f: np.ndarray,
    o_thr: float,
    f_thr: float,
    demo_thr: float,
    beta_hi: float,
    beta_mid: float,
    max_rejected: int | None = None,
) -> list[tuple[Verdict, float]]:
    """The rule for every partition of one demonstration (its scores ``o``, ``f``, shape
    (N,)): :func:`decide` on each, unless the demonstration-level occupancy (the mean of
    ``o``) is at or above ``demo_thr``, or (``max_rejected`` not None) :func:`decide`
    rejects more than ``max_rejected`` of its partitions; either rejects the demonstration
    whole."""
    if bool(np.mean(o) >= demo_thr):
        return [(Verdict.REJECT, 0.0)] * len(o)
    rule = [decide(oi, fi, o_thr, f_thr, beta_hi, beta_mid) for oi, fi in zip(o, f, strict=True)]
    if max_rejected is not None and sum(v is Verdict.REJECT for v, _ in rule) > max_rejected:
        return [(Verdict.REJECT, 0.0)] * len(o)
    return rule


class PartitionScorer:
    """Distances of demonstration partitions to the trusted clean partitions T_C,i."""

    def __init__(self, trusted: Sequence[Trajectory], cfg: LearnerConfig) -> None:
        if len(trusted) < 2:
            raise ValueError("the trusted clean set needs at least 2 trajectories")
        self.cfg = cfg
        n = cfg.n_partitions
        _check_partitions(trusted, n)
        states = np.concatenate([t.obs[:-1] for t in trusted]).astype(np.float64)
        self.mu = states.mean(axis=0)
        self.sd = states.std(axis=0)
        self.sd[self.sd < 1e-6] = 1.0
        self.trusted = list(trusted)
        self.cell_fn = self._fit_cells(self.trusted)
        # Per partition: the clean curves and the pooled clean visitation counts.
        self.ref_curves: list[list[np.ndarray]] = [[] for _ in range(n)]
        self.ref_cells: list[list[np.ndarray]] = [[] for _ in range(n)]
        for parts in self._features(self.trusted):
            for i, (curve, cells) in enumerate(parts):
                self.ref_curves[i].append(curve)
                self.ref_cells[i].append(cells)
        self.ref_counts = [cell_counts(np.concatenate(c)) for c in self.ref_cells]
        self.ref_tables = [policy_table(c, self.cfg.smoothing) for c in self.ref_counts]
        self.ref_packed = [pack(c) for c in self.ref_curves]
        self._clean: tuple[np.ndarray, np.ndarray] | None = None

    # -- features
    def curve(self, obs: np.ndarray, acts: np.ndarray) -> np.ndarray:
        """The curve of one partition: its standardised states beside its local action
        frequencies."""
        acts = np.asarray(acts)
        return self._curves(np.asarray(obs, np.float64), acts, np.array([0]), np.array([len(acts)]))

    def _curves(
        self, obs: np.ndarray, acts: np.ndarray, part_lo: np.ndarray, part_hi: np.ndarray
    ) -> np.ndarray:
        """Curve rows of consecutive steps (float64 ``obs``, ``acts``) cut into partitions
        ``[part_lo[k], part_hi[k])`` that tile them: standardised states beside the centred
        moving average of the one-hot actions (the local action frequencies), each window
        clipped to its partition. Action counts are integers, so differences of one
        cumulative sum over all steps are exact: any cut gives each partition the values
        it has alone."""
        z = (obs - self.mu) / self.sd
        onehot = np.eye(N_ACTIONS)[acts]
        w = int(self.cfg.action_window)
        if w > 1:
            sizes = part_hi - part_lo
            lo_of, hi_of = np.repeat(part_lo, sizes), np.repeat(part_hi, sizes)
            pos = np.arange(len(acts))
            lo = np.clip(pos - w // 2, lo_of, hi_of)
            hi = np.clip(pos + (w - w // 2), lo_of, hi_of)
            c = np.cumsum(np.vstack([np.zeros((1, N_ACTIONS)), onehot]), axis=0)
            onehot = (c[hi] - c[lo]) / (hi - lo)[:, None]
        return np.ascontiguousarray(np.concatenate([z, onehot * self.cfg.action_weight], axis=1))

    def _fit_cells(self, trusted: Sequence[Trajectory]):
        states = np.concatenate([t.obs[:-1] for t in trusted]).astype(np.float64)
        if self.cfg.cells == "grid":
            grid = OccupancyGrid.fit(states, n_bins=self.cfg.n_bins, dims=self.cfg.occupancy_dims)
            return grid.cells
        if self.cfg.cells == "tree":
            acts = np.concatenate([t.acts for t in trusted])
            tree = ActionTree.fit(
                states[:, list(self.cfg.occupancy_dims)],
                acts,
                n_classes=N_ACTIONS,
                max_depth=self.cfg.tree_depth,
                min_leaf=self.cfg.tree_min_leaf,
            )
            dims = list(self.cfg.occupancy_dims)
            return lambda x: tree.cells(np.asarray(x, np.float64)[:, dims])
        raise ValueError(f"unknown cells {self.cfg.cells!r}; use 'tree' or 'grid'")

    def cells(self, obs: np.ndarray, acts: np.ndarray, cell_fn=None) -> np.ndarray:
        fn = cell_fn or self.cell_fn
        return fn(np.asarray(obs, np.float64)) * N_ACTIONS + np.asarray(acts)

    def _features(self, trajs: Sequence[Trajectory]) -> list[list[tuple[np.ndarray, np.ndarray]]]:
        """Per trajectory, per partition: (curve, state-action cells), the same values as
        :meth:`curve` and :meth:`cells` of each partition, computed in one pass over every
        step of ``trajs`` (standardisation, cells and the windowed action frequencies
        vectorised; the windows stop at partition bounds as they do per partition)."""
        if not trajs:
            return []
        n = self.cfg.n_partitions
        bounds = [partition_bounds(len(t), n) for t in trajs]
        obs = np.concatenate([np.asarray(t.obs[: len(t)], np.float64) for t in trajs])
        acts = np.concatenate([np.asarray(t.acts) for t in trajs])
        cells = self.cell_fn(obs) * N_ACTIONS + acts
        # every step's partition [lo, hi) in the concatenation
        starts = np.cumsum([0] + [len(t) for t in trajs])[:-1]
        cuts = [s0 + np.asarray(b) for s0, b in zip(starts, bounds, strict=True)]
        part_lo = np.concatenate([c[:-1] for c in cuts])
        part_hi = np.concatenate([c[1:] for c in cuts])
        feats = self._curves(obs, acts, part_lo, part_hi)
        out = []
        for d in range(len(trajs)):
            parts = []
            for k in range(d * n, (d + 1) * n):
                a, b = part_lo[k], part_hi[k]
                parts.append((feats[a:b], cells[a:b]))  # row slices: contiguous
            out.append(parts)
        return out

    def score(self, demos: Sequence[Trajectory]) -> tuple[np.ndarray, np.ndarray]:
        """(o, f), each of shape (len(demos), N)."""
        n = self.cfg.n_partitions
        _check_partitions(demos, n)
        o = np.zeros((len(demos), n))
        queries: list[list[np.ndarray]] = [[] for _ in range(n)]
        for d, parts in enumerate(self._features(demos)):
            for i, (curve, cells) in enumerate(parts):
                o[d, i] = occupancy_distance(cells, *self.ref_tables[i])
                queries[i].append(curve)
        f = np.zeros((len(demos), n))
        if demos:
            for i in range(n):
                qflat, qoff = pack(queries[i])
                f[:, i] = average_frechet_packed(qflat, qoff, *self.ref_packed[i])
        return o, f

    def visitation(self, demos: Sequence[Trajectory]) -> np.ndarray:
        """(len(demos), N): the true occupancy-measure distance of every partition to T_C,i
        (:func:`components.occupancy.visitation_distance`, on the cells of ``o``): compared
        with ``o`` by ``python -m harness.sweep.separability``, not used by the rule."""
        _check_partitions(demos, self.cfg.n_partitions)
        return np.array(
            [
                [visitation_distance(cells, self.ref_counts[i]) for i, (_, cells) in enumerate(p)]
                for p in self._features(demos)
            ]
        ).reshape(len(demos), self.cfg.n_partitions)

    def clean_scores(self) -> tuple[np.ndarray, np.ndarray]:
        """Held-out (o, f) of every trusted partition, shape (M, N) (computed once)."""
        if self._clean is None:
            self._clean = self._clean_scores()
        return self._clean

    def _clean_scores(self) -> tuple[np.ndarray, np.ndarray]:
        """Held-out (o, f) of every trusted partition, shape (M, N).

        f: each trusted partition against the other M - 1 (leave-one-out). o: K folds of
        T_C; the cells and pi_C are refitted on the other folds, so a clean partition is
        scored exactly as an unseen clean demonstration would be.
        """
        m, n = len(self.trusted), self.cfg.n_partitions
        o = np.zeros((m, n))
        f = np.zeros((m, n))
        for i in range(n):
            pw = pairwise_frechet(self.ref_curves[i], self.ref_curves[i])
            f[:, i] = (pw.sum(axis=1) - np.diag(pw)) / (m - 1)
        k = max(2, min(self.cfg.folds, m))
        fold = np.arange(m) % k
        for j in range(k):
            train = [t for t, g in zip(self.trusted, fold, strict=True) if g != j]
            fn = self._fit_cells(train)
            counts = [dict() for _ in range(n)]
            for t in train:
                b = partition_bounds(len(t), n)
                for i in range(n):
                    for key, c in cell_counts(
                        self.cells(t.obs[b[i] : b[i + 1]], t.acts[b[i] : b[i + 1]], fn)
                    ).items():
                        counts[i][key] = counts[i].get(key, 0) + c
            tables = [policy_table(c, self.cfg.smoothing) for c in counts]
            for row in np.flatnonzero(fold == j):
                t = self.trusted[row]
                b = partition_bounds(len(t), n)
                for i in range(n):
                    o[row, i] = occupancy_distance(
                        self.cells(t.obs[b[i] : b[i + 1]], t.acts[b[i] : b[i + 1]], fn), *tables[i]
                    )
        return o, f

    def clean_thresholds(self, quantile: float | None = None) -> tuple[float, float]:
        q = self.cfg.threshold_quantile if quantile is None else quantile
        o, f = self.clean_scores()
        return float(np.quantile(o, q)), float(np.quantile(f, q))

    def clean_demo_threshold(self, quantile: float | None = None) -> float:
        """Quantile of T_C's held-out demonstration-level occupancy (mean o per trajectory)."""
        q = self.cfg.demo_quantile if quantile is None else quantile
        if q is None:
            return math.inf
        o, _ = self.clean_scores()
        return float(np.quantile(o.mean(axis=1), q))


def unscored_decisions(
    demos: Sequence[Trajectory], cfg: LearnerConfig, *, round: int = 0, match: str = ""
) -> list[PartitionDecision]:
    """One ACCEPT_HI decision per partition of each demonstration, unscored (o and f NaN,
    thresholds inf)."""
    out = []
    for t in demos:
        b = partition_bounds(len(t), cfg.n_partitions)
        for i in range(cfg.n_partitions):
            out.append(
                PartitionDecision(
                    round=round,
                    traj_id=t.id,
                    partition=i,
                    start=b[i],
                    stop=b[i + 1],
                    occupancy=math.nan,
                    frechet=math.nan,
                    o_thr=math.inf,
                    f_thr=math.inf,
                    verdict=Verdict.ACCEPT_HI,
                    beta=cfg.beta_hi,
                    match=match,
                )
            )
    return out
