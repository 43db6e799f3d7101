"""The learner's occupancy distance and its state cells (quantile grid or CART tree).

The 8-D LunarLander state space is continuous, so occupancy is measured on cells fitted
**only on the trusted clean states**, never on demonstrations.

Occupancy distance (:func:`occupancy_distance`)
-----------------------------------------------
A step is the state-action key ``cell(s) * N_ACTIONS + a``. From the keys of the clean
partitions T_C,i, :func:`policy_table` estimates the clean policy pi_C(a | cell), smoothed
towards the partitions' action mix; the distance of a partition is the total variation
between its state-action visitation p(c, a) and the visitation the clean policy would
produce on the same state visitation p(c)::

    o = 1/2 * sum_{c, a} |p(c, a) - p(c) pi_C(a | c)|   in [0, 1].

A cell no clean state visits gets the prior action mix.

Quantile grid (:class:`OccupancyGrid`)
--------------------------------------

* a continuous dimension (by default 0..5: x, y, vx, vy, angle, angular velocity) with
  clean values in ``[lo, hi]`` gets the cut points ``lo``, the interior quantiles
  ``1/B, ..., (B-1)/B`` of the clean values (``B = n_bins``; ties merged) and ``hi``.
  That gives ``B`` bins covering ``[lo, hi]`` plus one *underflow* bin (``x < lo``) and one
  *overflow* bin (``x > hi``) that no clean state occupies;
* a binary dimension (by default 6 and 7, the leg contacts) has two bins, ``x < 0.5`` and
  ``x >= 0.5``.

A state's cell is the mixed-radix integer of its per-dimension bins (``dims`` selects the
dimensions used; default all 8). The occupancy measure of a set of states S is the
empirical distribution ``p_S(c) = |{s in S : cell(s) = c}| / |S|`` over cells.

Cell tree (:class:`ActionTree`, the default)
--------------------------------------------
The learner's occupancy distance needs cells in which the clean expert's action is nearly
constant: a quantile grid cuts where the data is, not where the expert's decision
changes. A classification tree grown on the trusted clean set (state -> the expert's
action, Gini impurity, axis-aligned splits at midpoints between sorted clean values) cuts
exactly there. Its leaves are the cells; nothing about the demonstrations enters the fit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, cast

import numpy as np

from components.types import N_ACTIONS

__all__ = [
    "ActionTree",
    "OccupancyGrid",
    "cell_counts",
    "occupancy_distance",
    "policy_table",
    "visitation_distance",
]


def _as_states(states: Any, name: str = "states") -> np.ndarray:
    if isinstance(states, np.ndarray):
        arr = states
    elif isinstance(states, Sequence) and len(states) > 0 and np.ndim(states[0]) == 2:
        arr = np.concatenate([np.asarray(s) for s in states], axis=0)
    else:
        arr = np.asarray(states)
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape (n, state_dim), got shape {arr.shape}")
    if len(arr) == 0:
        raise ValueError(f"{name} is empty: an occupancy measure needs at least one state")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has non-finite values")
    return arr


class OccupancyGrid:
    """Discretisation of the state space, fitted on clean states only (see module docs).

    ``edges[i]`` are the sorted cut points of dimension ``dims[i]``: a value x falls in bin
    ``searchsorted(edges[i], x, side="right")``, one of ``len(edges[i]) + 1`` bins. Cell ids
    are mixed-radix integers of the bins, the last dimension varying fastest.
    """

    def __init__(self, dims: Sequence[int], edges: Sequence[Any], binary: Sequence[bool]):
        self.dims = tuple(int(d) for d in dims)
        self.edges = tuple(np.array(e, dtype=np.float64, copy=True) for e in edges)
        self.binary = tuple(bool(b) for b in binary)
        if not self.dims or len(set(self.dims)) != len(self.dims) or min(self.dims) < 0:
            raise ValueError(f"dims must be distinct non-negative integers, got {self.dims}")
        if not len(self.edges) == len(self.binary) == len(self.dims):
            raise ValueError("need one edge array and one binary flag per dimension")
        for d, e in zip(self.dims, self.edges, strict=True):
            if e.ndim != 1 or len(e) == 0 or np.any(np.diff(e) <= 0) or not np.isfinite(e).all():
                raise ValueError(f"edges of dim {d} must be finite, strictly increasing, non-empty")
            e.setflags(write=False)
        self.radix = tuple(len(e) + 1 for e in self.edges)
        n_cells = 1
        for r in self.radix:
            n_cells *= r
        if n_cells >= 2**62:
            raise ValueError(f"{n_cells} cells do not fit an int64 cell id: use fewer bins or dims")
        self.n_cells = n_cells
        strides = []
        s = 1
        for r in reversed(self.radix):
            strides.append(s)
            s *= r
        self.strides = tuple(reversed(strides))

    @classmethod
    def fit(
        cls,
        clean_states: Any,
        n_bins: int | Sequence[int] = 4,
        *,
        dims: Sequence[int] | None = None,
        binary_dims: Sequence[int] = (6, 7),
    ) -> OccupancyGrid:
        """Fit the grid on trusted clean states (n, state_dim), or a list of such arrays.

        ``n_bins``: quantile bins per continuous dimension inside the clean range (an int,
        or one per entry of ``dims``); each continuous dimension also gets an underflow and
        an overflow bin. ``dims``: state dimensions used (default all). ``binary_dims``:
        dimensions split at 0.5 instead (LunarLander's leg contacts); ignored if not used.
        """
        x = _as_states(clean_states, "clean_states")
        dims_t = tuple(range(x.shape[1])) if dims is None else tuple(int(d) for d in dims)
        if not dims_t or max(dims_t) >= x.shape[1] or min(dims_t) < 0:
            raise ValueError(f"dims {dims_t} out of range for states with {x.shape[1]} columns")
        if np.ndim(n_bins) > 0:
            bins = [int(b) for b in np.asarray(n_bins).ravel()]
        else:
            bins = [int(cast(int, n_bins))] * len(dims_t)
        if len(bins) != len(dims_t) or min(bins) < 1:
            raise ValueError(f"n_bins must be >= 1, one per dim, got {n_bins!r}")
        binset = {int(d) for d in binary_dims}
        edges = []
        binary = []
        for d, b in zip(dims_t, bins, strict=True):
            if d in binset:
                edges.append(np.array([0.5]))
                binary.append(True)
                continue
            col = x[:, d]
            lo, hi = float(col.min()), float(col.max())
            inner = np.quantile(col, np.linspace(0.0, 1.0, b + 1)[1:-1]) if b > 1 else np.zeros(0)
            e = np.unique(np.concatenate([[lo], inner, [np.nextafter(hi, np.inf)]]))
            edges.append(e)
            binary.append(False)
        return cls(dims_t, edges, binary)

    def cells(self, states: Any) -> np.ndarray:
        """int64 (n,): cell id of each state (n, state_dim)."""
        x = _as_states(states)
        if x.shape[1] <= max(self.dims):
            raise ValueError(f"states have {x.shape[1]} columns, the grid uses dims {self.dims}")
        out = np.zeros(len(x), dtype=np.int64)
        for d, e, s in zip(self.dims, self.edges, self.strides, strict=True):
            out += np.searchsorted(e, x[:, d], side="right").astype(np.int64) * s
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly description; :meth:`from_dict` rebuilds an identical grid."""
        return {
            "dims": list(self.dims),
            "edges": [e.tolist() for e in self.edges],
            "binary": list(self.binary),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> OccupancyGrid:
        return cls(data["dims"], data["edges"], data["binary"])

    def __repr__(self) -> str:
        return f"OccupancyGrid(dims={self.dims}, radix={self.radix}, n_cells={self.n_cells})"


class ActionTree:
    """Axis-aligned partition of the state space into leaves (cells)."""

    def __init__(
        self,
        feature: np.ndarray,
        threshold: np.ndarray,
        left: np.ndarray,
        right: np.ndarray,
        leaf: np.ndarray,
    ) -> None:
        self.feature = feature
        self.threshold = threshold
        self.left = left
        self.right = right
        self.leaf = leaf  # leaf id of each node, -1 for internal nodes
        self.n_leaves = int(leaf.max()) + 1

    @classmethod
    def fit(
        cls, x: np.ndarray, y: np.ndarray, *, n_classes: int, max_depth: int = 10, min_leaf: int = 5
    ) -> ActionTree:
        x = np.asarray(x, np.float64)
        y = np.asarray(y, np.int64)
        if len(x) != len(y) or len(x) == 0:
            raise ValueError(f"need matching, non-empty x and y, got {len(x)} and {len(y)}")
        feature, threshold, left, right = [], [], [], []

        def new_node() -> int:
            feature.append(-1)
            threshold.append(0.0)
            left.append(-1)
            right.append(-1)
            return len(feature) - 1

        root = new_node()
        stack = [(root, np.arange(len(x)), 0)]
        while stack:
            node, idx, depth = stack.pop()
            if depth >= max_depth or len(idx) < 2 * min_leaf:
                continue
            counts = np.bincount(y[idx], minlength=n_classes)
            if counts.max() == len(idx):
                continue  # pure
            best = _best_split(x[idx], y[idx], n_classes, min_leaf)
            if best is None:
                continue
            f, thr = best
            go_left = x[idx, f] <= thr
            lnode, rnode = new_node(), new_node()
            feature[node], threshold[node], left[node], right[node] = f, thr, lnode, rnode
            stack.append((rnode, idx[~go_left], depth + 1))
            stack.append((lnode, idx[go_left], depth + 1))
        feature_a = np.array(feature, np.int64)
        leaf = np.full(len(feature_a), -1, np.int64)
        is_leaf = feature_a < 0
        leaf[is_leaf] = np.arange(int(is_leaf.sum()))
        return cls(
            feature_a,
            np.array(threshold),
            np.array(left, np.int64),
            np.array(right, np.int64),
            leaf,
        )

    def cells(self, x: np.ndarray) -> np.ndarray:
        """Leaf (cell) id of each state, int64 (n,)."""
        x = np.atleast_2d(np.asarray(x, np.float64))
        node = np.zeros(len(x), np.int64)
        active = self.feature[node] >= 0
        while active.any():
            n = node[active]
            f = self.feature[n]
            go_left = x[np.flatnonzero(active), f] <= self.threshold[n]
            node[active] = np.where(go_left, self.left[n], self.right[n])
            active = self.feature[node] >= 0
        return self.leaf[node]


def _best_split(x: np.ndarray, y: np.ndarray, k: int, min_leaf: int):
    n, d = x.shape
    onehot = np.eye(k)[y]
    total = onehot.sum(axis=0)
    best_gain, best = 0.0, None
    parent = 1.0 - np.sum((total / n) ** 2)
    for f in range(d):
        order = np.argsort(x[:, f], kind="stable")
        xs = x[order, f]
        cum = np.cumsum(onehot[order], axis=0)[:-1]  # left counts for split after position i
        nl = np.arange(1, n)
        nr = n - nl
        valid = (xs[1:] > xs[:-1]) & (nl >= min_leaf) & (nr >= min_leaf)
        if not valid.any():
            continue
        gl = 1.0 - np.sum((cum / nl[:, None]) ** 2, axis=1)
        gr = 1.0 - np.sum(((total - cum) / nr[:, None]) ** 2, axis=1)
        gain = parent - (nl * gl + nr * gr) / n
        gain[~valid] = -np.inf
        i = int(np.argmax(gain))
        if gain[i] > best_gain + 1e-12:
            best_gain = float(gain[i])
            best = (f, float((xs[i] + xs[i + 1]) / 2))
    return best


# -- the learner's occupancy distance on state-action cells ------------------------------


def cell_counts(cells: np.ndarray) -> dict[int, int]:
    """Visits per state-action key (``state cell * N_ACTIONS + action``)."""
    u, c = np.unique(cells, return_counts=True)
    return dict(zip(u.tolist(), c.tolist(), strict=True))


def visitation_distance(cells: np.ndarray, counts: Mapping[int, int]) -> float:
    """A true occupancy-measure distance: total variation between the partition's
    state-action visitation and T_C's, 1/2 sum_{c,a} |p(c, a) - q(c, a)|, both estimated on
    the same state-action cells (``counts``: T_C's visits per cell, :func:`cell_counts`).
    Unlike :func:`occupancy_distance` it also sees a shift of the state distribution."""
    cells = np.asarray(cells)
    if len(cells) == 0:
        raise ValueError("an empty partition has no visitation")
    total = float(sum(counts.values()))
    if total <= 0:
        raise ValueError("the clean visitation has no visits")
    u, c = np.unique(cells, return_counts=True)
    p = c / len(cells)
    q = np.array([counts.get(int(k), 0) for k in u], np.float64) / total
    # cells the partition visits, plus the clean mass on cells it never visits
    return float(0.5 * (np.abs(p - q).sum() + (1.0 - q.sum())))


def policy_table(
    counts: Mapping[int, int], smoothing: float
) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """pi_C(a | cell) from state-action counts, smoothed towards the partition's action mix."""
    per_cell: dict[int, np.ndarray] = {}
    for key, c in counts.items():
        per_cell.setdefault(key // N_ACTIONS, np.zeros(N_ACTIONS))[key % N_ACTIONS] += c
    prior = np.zeros(N_ACTIONS)
    for v in per_cell.values():
        prior += v
    prior = (prior + 1.0) / (prior.sum() + N_ACTIONS)
    a = smoothing
    table = {k: (v + a * prior) / (v.sum() + a) for k, v in per_cell.items()}
    return table, prior


def occupancy_distance(cells: np.ndarray, table: dict[int, np.ndarray], prior: np.ndarray) -> float:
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
