"""Algorithm 1: the learner's partition filter, per-partition policies and their chaining.

Partitions
    A trajectory of T steps is cut into N equal partitions of steps
    ``[floor(i T / N), floor((i + 1) T / N))``; partition i of a demonstration is compared
    with partition i of every trajectory of the trusted clean set T_C. N larger than the
    shortest trajectory is an error (a partition would be empty).

Distances (see :mod:`components.distances` for the kernels)
    Both distances see the state *and* the action of each step, since an adversary may
    change either. States are standardised with the mean and standard deviation of T_C
    (never of the demonstrations).

    - o, the occupancy distance: total variation between the partition's empirical
      state-action visitation distribution and the pooled one of T_C,i, over the cells of
      a quantile grid fitted on T_C's states times the 4 actions.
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
    partition getting REJECT. A single partition's o rests on ~40 steps and a pi_C fitted on
    a handful of trajectories, so clean and modified partitions overlap; averaged over a
    whole demonstration the overlap nearly vanishes (AUC 0.99 vs 0.88-0.96 per partition on
    the default sweep). Explicit thresholds (``filter(demos, o_thr, f_thr)``) skip this
    check, meaning exactly Algorithm 1's per-partition rule, unless a ``demo_thr`` is given
    too (the game's learner moves scale all three thresholds).

Per-partition policies and chaining (options)
    Pi_i is first learned by behaviour cloning from T_C,i, then updated (warm start) on
    T_C,i plus the accepted partitions i, each accepted step weighted by its beta. The
    chained policy runs Pi_i as an option whose initiation set is the set of states a
    selector network, trained on T_C's states labelled with their partition index,
    assigns to partition i; an option terminates when the selector assigns the state to
    another partition. The running policy therefore knows its partition from the state
    alone: no step counter, so it needs no knowledge of the episode's length and works
    on any batch of states.

Across the rounds of a game (:meth:`DefendedLearner.play`)
    ``memory = "aggregate"`` keeps every partition accepted in any round; ``"redecide"``
    keeps every demonstration with its scores, decides all of them again under each
    round's thresholds and refits the policies whose accepted data changed (see
    :meth:`DefendedLearner.play`). DAgger rollouts of the current policy
    (:meth:`DefendedLearner.rollouts`), labelled by the expert, are decided like any
    demonstration.

The learner receives demonstrations only (plain :class:`Trajectory` records); it never
receives :class:`Modification` records. Only :func:`oracle_decisions`, made by the referee
for the sweep's ``oracle`` reference line, reads the ground truth.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from components import distances as dist
from components.policies import MLPPolicy, train_bc, train_bc_stacked
from components.types import N_ACTIONS, Modification, PartitionDecision, Trajectory, Verdict

__all__ = [
    "ChainedPolicy",
    "DefendedLearner",
    "LearnerConfig",
    "PartitionScorer",
    "RoundData",
    "RoundStats",
    "decide",
    "decide_demonstration",
    "oracle_decisions",
    "partition_bounds",
    "unscored_decisions",
]


MEMORIES = ("aggregate", "redecide")
"""How a learner carries demonstrations across the rounds of a game (LearnerConfig.memory)."""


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
            raise ValueError(f"threshold_quantile must be in (0, 1], got {self.threshold_quantile!r}")
        if self.demo_quantile is not None and not (0.0 < float(self.demo_quantile) <= 1.0):
            raise ValueError(f"demo_quantile must be in (0, 1] or None, got {self.demo_quantile!r}")
        if int(self.n_bins) < 1:
            raise ValueError(f"n_bins must be >= 1, got {self.n_bins!r}")
        if int(self.epochs) < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs!r}")
        if self.memory not in MEMORIES:
            raise ValueError(f"memory must be one of {', '.join(MEMORIES)}, got {self.memory!r}")
        if int(self.warm_updates) < 0:
            raise ValueError(f"warm_updates must be >= 0, got {self.warm_updates!r}")


def check_threshold(name: str, value: float) -> float:
    v = float(value)
    if not (v >= 0) or math.isnan(v):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def partition_bounds(length: int, n: int) -> np.ndarray:
    """Step boundaries of ``n`` equal partitions of a ``length``-step trajectory, shape (n + 1,)."""
    if n < 1:
        raise ValueError(f"number of partitions must be >= 1, got {n}")
    if n > length:
        raise ValueError(
            f"cannot cut a {length}-step trajectory into {n} partitions: N exceeds the shortest trajectory"
        )
    return (np.arange(n + 1, dtype=np.int64) * length) // n


def _check_partitions(trajs: Sequence[Trajectory], n: int) -> None:
    if not trajs:
        return
    shortest = min(len(t) for t in trajs)
    if n > shortest:
        raise ValueError(
            f"N = {n} partitions exceeds the shortest trajectory ({shortest} steps)"
        )


def decide(o: float, f: float, o_thr: float, f_thr: float, beta_hi: float, beta_mid: float
           ) -> tuple[Verdict, float]:
    """Algorithm 1's rule for one partition."""
    below_o, below_f = o < o_thr, f < f_thr
    if below_o and below_f:
        return Verdict.ACCEPT_HI, beta_hi
    if below_o or below_f:
        return Verdict.ACCEPT_MID, beta_mid
    return Verdict.REJECT, 0.0


def decide_demonstration(o: np.ndarray, f: np.ndarray, o_thr: float, f_thr: float,
                         demo_thr: float, beta_hi: float, beta_mid: float) -> list[tuple[Verdict, float]]:
    """The rule for every partition of one demonstration (its scores ``o``, ``f``, shape
    (N,)): :func:`decide` on each, unless the demonstration-level occupancy (the mean of
    ``o``) is at or above ``demo_thr``, which rejects the demonstration whole."""
    if bool(np.mean(o) >= demo_thr):
        return [(Verdict.REJECT, 0.0)] * len(o)
    return [decide(oi, fi, o_thr, f_thr, beta_hi, beta_mid) for oi, fi in zip(o, f, strict=True)]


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
        for t in trusted:
            for i, (curve, cells) in enumerate(self._parts(t)):
                self.ref_curves[i].append(curve)
                self.ref_cells[i].append(cells)
        self.ref_counts = [self._counts(np.concatenate(c)) for c in self.ref_cells]
        self.ref_tables = [self._policy_table(c) for c in self.ref_counts]
        self.ref_packed = [dist.pack(c) for c in self.ref_curves]
        self._clean: tuple[np.ndarray, np.ndarray] | None = None

    # -- features
    def curve(self, obs: np.ndarray, acts: np.ndarray) -> np.ndarray:
        z = (np.asarray(obs, np.float64) - self.mu) / self.sd
        onehot = np.eye(N_ACTIONS)[np.asarray(acts)]
        w = int(self.cfg.action_window)
        if w > 1:
            # centred moving average of the one-hot actions: the local action frequencies
            c = np.cumsum(np.vstack([np.zeros((1, N_ACTIONS)), onehot]), axis=0)
            n = len(onehot)
            lo = np.clip(np.arange(n) - w // 2, 0, n)
            hi = np.clip(np.arange(n) + (w - w // 2), 0, n)
            onehot = (c[hi] - c[lo]) / (hi - lo)[:, None]
        return np.ascontiguousarray(np.concatenate([z, onehot * self.cfg.action_weight], axis=1))

    def _fit_cells(self, trusted: Sequence[Trajectory]):
        states = np.concatenate([t.obs[:-1] for t in trusted]).astype(np.float64)
        if self.cfg.cells == "grid":
            grid = dist.OccupancyGrid.fit(states, n_bins=self.cfg.n_bins, dims=self.cfg.occupancy_dims)
            return grid.cells
        if self.cfg.cells == "tree":
            from components.tree import ActionTree

            acts = np.concatenate([t.acts for t in trusted])
            tree = ActionTree.fit(states[:, list(self.cfg.occupancy_dims)], acts, n_classes=N_ACTIONS,
                                  max_depth=self.cfg.tree_depth, min_leaf=self.cfg.tree_min_leaf)
            dims = list(self.cfg.occupancy_dims)
            return lambda x: tree.cells(np.asarray(x, np.float64)[:, dims])
        raise ValueError(f"unknown cells {self.cfg.cells!r}; use 'tree' or 'grid'")

    def cells(self, obs: np.ndarray, acts: np.ndarray, cell_fn=None) -> np.ndarray:
        fn = cell_fn or self.cell_fn
        return fn(np.asarray(obs, np.float64)) * N_ACTIONS + np.asarray(acts)

    def _counts(self, cells: np.ndarray) -> dict[int, int]:
        u, c = np.unique(cells, return_counts=True)
        return dict(zip(u.tolist(), c.tolist(), strict=True))

    def _parts(self, t: Trajectory):
        b = partition_bounds(len(t), self.cfg.n_partitions)
        for i in range(self.cfg.n_partitions):
            obs, acts = t.obs[b[i] : b[i + 1]], t.acts[b[i] : b[i + 1]]
            yield self.curve(obs, acts), self.cells(obs, acts)

    def _policy_table(self, counts: dict[int, int]) -> tuple[dict[int, np.ndarray], np.ndarray]:
        """pi_C(a | cell) from state-action counts, smoothed towards the partition's action mix."""
        per_cell: dict[int, np.ndarray] = {}
        for key, c in counts.items():
            per_cell.setdefault(key // N_ACTIONS, np.zeros(N_ACTIONS))[key % N_ACTIONS] += c
        prior = np.zeros(N_ACTIONS)
        for v in per_cell.values():
            prior += v
        prior = (prior + 1.0) / (prior.sum() + N_ACTIONS)
        a = self.cfg.smoothing
        table = {k: (v + a * prior) / (v.sum() + a) for k, v in per_cell.items()}
        return table, prior

    def _occupancy(self, cells: np.ndarray, table: dict[int, np.ndarray], prior: np.ndarray) -> float:
        """TV between the partition's state-action visitation and the clean policy's on the
        same state visitation: 1/2 sum_{c,a} |p(c, a) - p(c) pi_C(a | c)|."""
        n = len(cells)
        state = cells // N_ACTIONS
        act = cells % N_ACTIONS
        u, inv = np.unique(state, return_inverse=True)
        joint = np.zeros((len(u), N_ACTIONS))
        np.add.at(joint, (inv, act), 1.0)
        marg = joint.sum(axis=1, keepdims=True)
        pi = np.stack([table.get(int(c), prior) for c in u])
        return float(0.5 * np.abs(joint - marg * pi).sum() / n)

    def score(self, demos: Sequence[Trajectory]) -> tuple[np.ndarray, np.ndarray]:
        """(o, f), each of shape (len(demos), N)."""
        n = self.cfg.n_partitions
        _check_partitions(demos, n)
        o = np.zeros((len(demos), n))
        queries: list[list[np.ndarray]] = [[] for _ in range(n)]
        for d, t in enumerate(demos):
            for i, (curve, cells) in enumerate(self._parts(t)):
                o[d, i] = self._occupancy(cells, *self.ref_tables[i])
                queries[i].append(curve)
        f = np.zeros((len(demos), n))
        if demos:
            for i in range(n):
                qflat, qoff = dist.pack(queries[i])
                f[:, i] = dist.average_frechet_packed(qflat, qoff, *self.ref_packed[i])
        return o, f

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
            pw = dist.pairwise_frechet(self.ref_curves[i], self.ref_curves[i])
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
                    for key, c in self._counts(self.cells(t.obs[b[i]:b[i + 1]], t.acts[b[i]:b[i + 1]], fn)).items():
                        counts[i][key] = counts[i].get(key, 0) + c
            tables = [self._policy_table(c) for c in counts]
            for row in np.flatnonzero(fold == j):
                t = self.trusted[row]
                b = partition_bounds(len(t), n)
                for i in range(n):
                    o[row, i] = self._occupancy(self.cells(t.obs[b[i]:b[i + 1]], t.acts[b[i]:b[i + 1]], fn),
                                                *tables[i])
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


class ChainedPolicy:
    """Per-partition policies Pi_i chained as options, selected by partition from the state."""

    def __init__(self, selector: MLPPolicy, policies: Sequence[MLPPolicy], name: str = "chained") -> None:
        self.selector = selector
        self.policies = list(policies)
        self.name = name

    def partition_of(self, obs: np.ndarray) -> np.ndarray:
        """The option (partition index) whose initiation set holds each state."""
        return self.selector.predict(obs)

    def predict(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(obs, np.float32))
        part = self.partition_of(obs)
        acts = np.zeros(len(obs), np.int64)
        for i, pol in enumerate(self.policies):
            sel = part == i
            if sel.any():
                acts[sel] = pol.predict(obs[sel])
        return acts

    def weights(self) -> list[list[np.ndarray]]:
        """[selector weights, Pi_0 weights, ...]: plain numpy arrays, no Python objects."""
        return [self.selector.weights()] + [p.weights() for p in self.policies]

    @classmethod
    def from_weights(cls, arrays: Sequence[Sequence[np.ndarray]], name: str = "chained") -> ChainedPolicy:
        return cls(MLPPolicy.from_weights(arrays[0]), [MLPPolicy.from_weights(a) for a in arrays[1:]],
                   name=name)


@dataclasses.dataclass
class _PartData:
    obs: list[np.ndarray]
    acts: list[np.ndarray]
    w: list[np.ndarray]

    def arrays(self):
        return (np.concatenate(self.obs), np.concatenate(self.acts), np.concatenate(self.w))


DAGGER_SEED_BASE = 5_000_000
"""Reset seeds of the learner's DAgger rollouts start here: above every training seed of a
demonstration pool or trusted set, below the evaluation seeds."""


@dataclasses.dataclass(frozen=True)
class RoundData:
    """What a ``redecide`` learner needs to play a completed round again (resume, faults)."""

    round: int
    demos: tuple[Trajectory, ...]
    """Every demonstration of the round, DAgger-labelled rollouts included, in play order."""
    o_thr: float
    f_thr: float
    demo_thr: float


@dataclasses.dataclass(frozen=True)
class RoundStats:
    """What a round did to the demonstrations of earlier rounds (``redecide``; zeros for
    ``aggregate``), counted in partitions."""

    kept: int
    """Earlier partitions accepted before and now, with the same weight."""
    dropped: int
    """Partitions accepted before that this round rejects (or weighs differently)."""
    regained: int
    """Earlier partitions accepted now that the previous round did not accept."""


class DefendedLearner:
    """Algorithm 1 over one or many rounds: filter, update the Pi_i, chain them.

    Across rounds the learner either keeps every partition it ever accepted (``memory =
    "aggregate"``: the DAgger data set grows round after round) or decides every
    demonstration it holds again each round (``"redecide"``, :meth:`play`).
    """

    def __init__(self, trusted: Sequence[Trajectory], cfg: LearnerConfig | None = None, *,
                 seed: int = 0) -> None:
        self.cfg = cfg or LearnerConfig()
        self.seed = int(seed)
        self.scorer = PartitionScorer(trusted, self.cfg)
        n = self.cfg.n_partitions
        self.data = [_PartData([], [], []) for _ in range(n)]
        self.sel_obs: list[np.ndarray] = []
        self.sel_y: list[np.ndarray] = []
        sel_obs, sel_y = self.sel_obs, self.sel_y
        for t in trusted:
            b = partition_bounds(len(t), n)
            for i in range(n):
                d = self.data[i]
                d.obs.append(np.asarray(t.obs[b[i] : b[i + 1]]))
                d.acts.append(np.asarray(t.acts[b[i] : b[i + 1]]))
                d.w.append(np.ones(b[i + 1] - b[i], np.float32))
                sel_obs.append(np.asarray(t.obs[b[i] : b[i + 1]]))
                sel_y.append(np.full(b[i + 1] - b[i], i))
        self.trusted_data = [_PartData(list(d.obs), list(d.acts), list(d.w)) for d in self.data]
        self.trusted_sel = (list(sel_obs), list(sel_y))
        self.selector = self._train_selector()
        self.base = [self._train(i, init=None) for i in range(n)]
        self.base_selector = self.selector
        self.policies = list(self.base)
        self._thresholds: tuple[float, float] | None = None
        self.store: list[tuple[Trajectory, np.ndarray, np.ndarray]] = []
        """``redecide``: every demonstration received, with its (o, f) rows."""
        self.current: dict[tuple[int, int], float] = {}
        """``redecide``: (store index, partition) -> beta of what is accepted now."""

    def _train_selector(self, init: MLPPolicy | None = None, updates: int = 0,
                        round: int = 0) -> MLPPolicy:
        """The selector from scratch, or (``updates`` > 0) continued from ``init`` for about
        that many steps (at least one pass over the data)."""
        epochs, min_updates = (1, updates) if updates else (self.cfg.epochs, self.cfg.min_updates)
        return train_bc(np.concatenate(self.sel_obs), np.concatenate(self.sel_y),
                        seed=self.seed + 7_919 * int(round) * bool(updates), epochs=epochs,
                        n_classes=self.cfg.n_partitions, hidden=self.cfg.hidden, init=init,
                        name="selector", min_updates=min_updates)

    def _train(self, i: int, init: MLPPolicy | None) -> MLPPolicy:
        """A full fit of Pi_i from ``init`` on its data (the budget-bound refits of
        :meth:`play` train the Pi_i together: :func:`train_bc_stacked`)."""
        obs, acts, w = self.data[i].arrays()
        return train_bc(obs, acts, w, seed=self.seed * 101 + i, epochs=self.cfg.epochs,
                        hidden=self.cfg.hidden, init=init, name=f"pi_{i}",
                        min_updates=self.cfg.min_updates)

    @property
    def policy(self) -> ChainedPolicy:
        return ChainedPolicy(self.selector, self.policies)

    def default_thresholds(self) -> tuple[float, float]:
        if self._thresholds is None:
            self._thresholds = self.scorer.clean_thresholds()
        return self._thresholds

    def default_demo_threshold(self) -> float:
        """The demonstration-level threshold from T_C (inf when ``demo_quantile`` is None)."""
        return self.scorer.clean_demo_threshold()

    def filter(self, demos: Sequence[Trajectory], o_thr: float | None = None,
               f_thr: float | None = None, *, demo_thr: float | None = None, round: int = 0,
               match: str = "") -> list[PartitionDecision]:
        """Score and decide every partition of every demonstration.

        ``demo_thr``: the demonstration-level threshold; by default T_C's under the default
        thresholds and none (inf) when ``o_thr`` / ``f_thr`` are given."""
        o_thr, f_thr, demo_thr = self._thresholds_of(o_thr, f_thr, demo_thr)
        o, f = self.scorer.score(demos)
        return self._decide(demos, o, f, o_thr, f_thr, demo_thr, round=round, match=match)

    def _thresholds_of(self, o_thr: float | None, f_thr: float | None,
                       demo_thr: float | None) -> tuple[float, float, float]:
        defaults = o_thr is None and f_thr is None
        d_o, d_f = self.default_thresholds() if (o_thr is None or f_thr is None) else (o_thr, f_thr)
        o_thr = check_threshold("o_thr", d_o if o_thr is None else o_thr)
        f_thr = check_threshold("f_thr", d_f if f_thr is None else f_thr)
        if demo_thr is None:
            demo_thr = self.default_demo_threshold() if defaults else math.inf
        return o_thr, f_thr, check_threshold("demo_thr", demo_thr)

    def _decide(self, demos: Sequence[Trajectory], o: np.ndarray, f: np.ndarray, o_thr: float,
                f_thr: float, demo_thr: float, *, round: int, match: str) -> list[PartitionDecision]:
        out = []
        for d, t in enumerate(demos):
            b = partition_bounds(len(t), self.cfg.n_partitions)
            rule = decide_demonstration(o[d], f[d], o_thr, f_thr, demo_thr, self.cfg.beta_hi,
                                        self.cfg.beta_mid)
            for i, (verdict, beta) in enumerate(rule):
                out.append(PartitionDecision(
                    round=round, traj_id=t.id, partition=i, start=b[i], stop=b[i + 1],
                    occupancy=o[d, i], frechet=f[d, i], o_thr=o_thr, f_thr=f_thr,
                    verdict=verdict, beta=beta, match=match,
                ))
        return out

    def clone(self) -> DefendedLearner:
        """An independent copy (data lists and policies copied; the read-only scorer,
        arrays and networks shared: updates never modify them in place)."""
        twin = object.__new__(DefendedLearner)
        twin.__dict__.update(self.__dict__)
        twin.data = [_PartData(list(d.obs), list(d.acts), list(d.w)) for d in self.data]
        twin.sel_obs, twin.sel_y = list(self.sel_obs), list(self.sel_y)
        twin.policies = list(self.policies)
        twin.base = list(self.base)
        twin.store = list(self.store)
        twin.current = dict(self.current)
        return twin

    def unscored(self, demos: Sequence[Trajectory], *, round: int = 0, match: str = "") -> list[PartitionDecision]:
        """One ACCEPT_HI decision per partition without scoring it (o and f NaN, thresholds
        inf): for a caller that decides by other means (the sweep's oracle)."""
        return unscored_decisions(demos, self.cfg, round=round, match=match)

    def update(self, demos: Sequence[Trajectory], decisions: Sequence[PartitionDecision]) -> ChainedPolicy:
        """Add the accepted partitions (weighted by beta) and retrain the Pi_i they touch."""
        return self._retrain(self._add(demos, decisions))

    def restore(self, rounds: Sequence[tuple[Sequence[Trajectory], Sequence[PartitionDecision]]]
                | Sequence[RoundData]) -> ChainedPolicy:
        """Rebuild the state after the given rounds, in order, on a fresh learner.

        ``aggregate``: each round's (demonstrations, decisions); every touched Pi_i and the
        selector are trained once (every fit is seeded and starts from the same point,
        ``base[i]`` or a fresh selector, on the whole data set, so the result equals the
        state reached round by round). ``redecide``: each round's :class:`RoundData`,
        played again in order (:meth:`play`), which reproduces every fit."""
        if self.cfg.memory == "redecide":
            policy = self.policy
            for rd in rounds:
                if not isinstance(rd, RoundData):
                    raise TypeError("a redecide learner restores from RoundData records")
                policy, _, _ = self.play(rd.demos, rd.o_thr, rd.f_thr, rd.demo_thr, round=rd.round)
            return policy
        touched: set[int] = set()
        for demos, decisions in rounds:
            touched |= self._add(demos, decisions)
        return self._retrain(touched)

    def _add(self, demos: Sequence[Trajectory], decisions: Sequence[PartitionDecision]) -> set[int]:
        by_id = {t.id: t for t in demos}
        touched = set()
        for dec in decisions:
            if not dec.accepted or dec.beta <= 0:
                continue
            t = by_id[dec.traj_id]
            d = self.data[dec.partition]
            d.obs.append(np.asarray(t.obs[dec.start : dec.stop]))
            d.acts.append(np.asarray(t.acts[dec.start : dec.stop]))
            d.w.append(np.full(dec.stop - dec.start, dec.beta, np.float32))
            self.sel_obs.append(np.asarray(t.obs[dec.start : dec.stop]))
            self.sel_y.append(np.full(dec.stop - dec.start, dec.partition))
            touched.add(dec.partition)
        return touched

    def _retrain(self, touched: set[int]) -> ChainedPolicy:
        for i in sorted(touched):
            self.policies[i] = self._train(i, init=self.base[i])
        if touched:
            # the initiation sets follow the accepted data too: more states covered
            self.selector = self._train_selector()
        return self.policy

    def fit(self, demos: Sequence[Trajectory], o_thr: float | None = None, f_thr: float | None = None,
            *, demo_thr: float | None = None, round: int = 0,
            match: str = "") -> tuple[ChainedPolicy, list[PartitionDecision]]:
        decisions = self.filter(demos, o_thr, f_thr, demo_thr=demo_thr, round=round, match=match)
        return self.update(demos, decisions), decisions

    # -- the game: one round
    def play(self, demos: Sequence[Trajectory], o_thr: float, f_thr: float, demo_thr: float, *,
             round: int = 0, match: str = "") -> tuple[ChainedPolicy, list[PartitionDecision], RoundStats]:
        """One round of the game under the thresholds ``(o_thr, f_thr, demo_thr)``.

        Returns the policy, the decisions on this round's demonstrations and what happened
        to the earlier ones. ``aggregate``: Algorithm 1 on the new demonstrations, whose
        accepted partitions join the data for good (:meth:`fit`). ``redecide``: the new
        demonstrations join every earlier one with their scores; all are decided again
        under this round's thresholds and the data set becomes T_C plus what is accepted
        now. Each Pi_i (and the selector) whose accepted data is unchanged is kept; one
        whose data only grew continues from its current weights for ``warm_updates``
        steps; one that lost data is refitted from its trusted base (T_C's policy) for as
        many steps, seeded by the partition alone, so that it is a function of the
        current data and a partition a stricter round rejects leaves no trace; one with
        nothing accepted is T_C's policy itself. ``warm_updates`` = 0: every refit is a
        full fit from the trusted base.
        """
        o_thr, f_thr, demo_thr = self._thresholds_of(o_thr, f_thr, demo_thr)
        n = self.cfg.n_partitions
        o, f = self.scorer.score(demos) if demos else (np.zeros((0, n)),) * 2
        if self.cfg.memory == "aggregate":
            decisions = self._decide(demos, o, f, o_thr, f_thr, demo_thr, round=round, match=match)
            return self.update(demos, decisions), decisions, RoundStats(0, 0, 0)
        n_before = len(self.store)
        self.store.extend(zip(demos, o, f, strict=True))
        # every demonstration held, decided under this round's thresholds (the new ones last)
        every = self._decide([t for t, _, _ in self.store],
                             np.array([r for _, r, _ in self.store]).reshape(-1, n),
                             np.array([r for _, _, r in self.store]).reshape(-1, n),
                             o_thr, f_thr, demo_thr, round=round, match=match)
        decisions = every[n_before * n:]
        accepted = {(k // n, d.partition): d.beta for k, d in enumerate(every)
                    if d.accepted and d.beta > 0}
        earlier = {key: b for key, b in accepted.items() if key[0] < n_before}
        kept = sum(1 for key, b in earlier.items() if self.current.get(key) == b)
        dropped = sum(1 for key, b in self.current.items() if accepted.get(key) != b)
        regained = len(earlier) - kept
        self._rebuild(accepted, round)
        return self.policy, decisions, RoundStats(kept, dropped, regained)

    def _rebuild(self, accepted: dict[tuple[int, int], float], round: int) -> None:
        """Make T_C plus ``accepted`` the data set and refit what it changed (see :meth:`play`)."""
        n = self.cfg.n_partitions
        old = self.current
        self.data = [_PartData(list(d.obs), list(d.acts), list(d.w)) for d in self.trusted_data]
        self.sel_obs, self.sel_y = list(self.trusted_sel[0]), list(self.trusted_sel[1])
        for (k, i), beta in sorted(accepted.items()):
            t = self.store[k][0]
            b = partition_bounds(len(t), n)
            obs = np.asarray(t.obs[b[i] : b[i + 1]])
            d = self.data[i]
            d.obs.append(obs)
            d.acts.append(np.asarray(t.acts[b[i] : b[i + 1]]))
            d.w.append(np.full(len(obs), beta, np.float32))
            self.sel_obs.append(obs)
            self.sel_y.append(np.full(len(obs), i))
        self.current = dict(accepted)
        warm = int(self.cfg.warm_updates)
        changed_any = lost_any = False
        fits: list[tuple[int, MLPPolicy, int]] = []  # (partition, start, seed) of the warm-budget fits
        for i in range(n):
            was = {key: b for key, b in old.items() if key[1] == i}
            now = {key: b for key, b in accepted.items() if key[1] == i}
            if was == now:
                continue
            changed_any = True
            lost = any(now.get(key) != b for key, b in was.items())
            lost_any |= lost
            if not now:  # nothing of partition i accepted any more: T_C's policy itself
                self.policies[i] = self.base[i]
            elif warm == 0:  # a full fit from T_C's policy
                self.policies[i] = self._train(i, init=self.base[i])
            elif lost:  # from T_C's policy, seeded by the partition: a function of the data alone
                fits.append((i, self.base[i], self.seed * 101 + i))
            else:  # the data only grew: continue
                fits.append((i, self.policies[i], self.seed * 101 + i + 7_919 * int(round)))
        if fits:  # the Pi_i to refit train together, as one stacked model
            fitted = train_bc_stacked(
                [self.data[i].arrays() for i, _, _ in fits], [init for _, init, _ in fits],
                seeds=[seed for _, _, seed in fits], updates=warm,
                names=[f"pi_{i}" for i, _, _ in fits])
            for (i, _, _), pol in zip(fits, fitted, strict=True):
                self.policies[i] = pol
        if changed_any:
            if not accepted:
                self.selector = self.base_selector
            elif warm == 0:
                self.selector = self._train_selector()
            elif lost_any:
                self.selector = self._train_selector(init=self.base_selector, updates=warm, round=0)
            else:
                self.selector = self._train_selector(init=self.selector, updates=warm, round=round)

    def dagger_seeds(self, round: int, n: int) -> list[int]:
        """Reset seeds of the learner's own rollouts in ``round`` (disjoint from every
        demonstration and evaluation seed)."""
        return [DAGGER_SEED_BASE + self.seed * 100_000 + int(round) * 1_000 + k for k in range(n)]

    def rollouts(self, round: int, n: int, *, id_base: int = 2_000_000) -> list[Trajectory]:
        """DAgger's first half: ``n`` episodes of the current policy, to be labelled by the
        expert (whose labels pass the same filter as any demonstration)."""
        return self._visits(self.dagger_seeds(round, n),
                            [id_base + int(round) * 1_000 + k for k in range(n)])

    def _visits(self, seeds: Sequence[int], ids: Sequence[int]) -> list[Trajectory]:
        """Episodes of the current policy long enough to cut into N partitions."""
        from components.env import rollout

        visits = rollout(self.policy, seeds, source="dagger", ids=ids)
        return [t for t in visits if len(t) >= self.cfg.n_partitions]

    def dagger(self, label: Callable[[np.ndarray], np.ndarray], seeds: Sequence[int],
               o_thr: float | None = None, f_thr: float | None = None, *, round: int = 0,
               match: str = "", id_base: int = 1_000_000) -> tuple[ChainedPolicy, list[PartitionDecision], list[Trajectory]]:
        """One DAgger iteration: roll out the current policy on ``seeds``, have the expert
        (``label``, which may lie) label every visited state, and pass the labelled
        rollouts through the same accept/reject filter before the update."""
        visits = self._visits(seeds, [id_base + k for k in range(len(seeds))])
        labelled = [t.replace(acts=np.asarray(label(t.obs[:-1]), np.int64)) for t in visits]
        policy, decisions = self.fit(labelled, o_thr, f_thr, round=round, match=match)
        return policy, decisions, labelled


def partition_modified(decisions: Sequence[PartitionDecision], mods: Sequence[Modification]) -> np.ndarray:
    """Ground truth per decision: does the partition contain a modified step? (referee only)"""
    from components.game_rules import partition_is_modified

    by_id = {m.traj_id: m for m in mods}
    return np.array([partition_is_modified(d, by_id.get(d.traj_id)) for d in decisions], bool)


def unscored_decisions(demos: Sequence[Trajectory], cfg: LearnerConfig, *, round: int = 0,
                       match: str = "") -> list[PartitionDecision]:
    """One ACCEPT_HI decision per partition of each demonstration, unscored (o and f NaN,
    thresholds inf)."""
    out = []
    for t in demos:
        b = partition_bounds(len(t), cfg.n_partitions)
        for i in range(cfg.n_partitions):
            out.append(PartitionDecision(
                round=round, traj_id=t.id, partition=i, start=b[i], stop=b[i + 1],
                occupancy=math.nan, frechet=math.nan, o_thr=math.inf, f_thr=math.inf,
                verdict=Verdict.ACCEPT_HI, beta=cfg.beta_hi, match=match,
            ))
    return out


def oracle_decisions(demos: Sequence[Trajectory], mods: Sequence[Modification],
                     cfg: LearnerConfig) -> list[PartitionDecision]:
    """The oracle's decisions, from the ground truth (so made by the referee, never by a
    learner): every partition holding a modified step rejected, every other accepted with
    beta_hi."""
    decisions = unscored_decisions(demos, cfg)
    truth = partition_modified(decisions, mods)
    return [
        dataclasses.replace(d, verdict=Verdict.REJECT if bad else Verdict.ACCEPT_HI,
                            beta=0.0 if bad else cfg.beta_hi)
        for d, bad in zip(decisions, truth, strict=True)
    ]
