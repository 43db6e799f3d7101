"""A small CART tree that discretises the state space into cells fitted on clean data.

The learner's occupancy distance needs cells in which the clean expert's action is nearly
constant: a quantile grid cuts where the data is, not where the expert's decision
changes. A classification tree grown on the trusted clean set (state -> the expert's
action, Gini impurity, axis-aligned splits at midpoints between sorted clean values) cuts
exactly there. Its leaves are the cells; nothing about the demonstrations enters the fit.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ActionTree"]


class ActionTree:
    """Axis-aligned partition of the state space into leaves (cells)."""

    def __init__(self, feature: np.ndarray, threshold: np.ndarray, left: np.ndarray,
                 right: np.ndarray, leaf: np.ndarray) -> None:
        self.feature = feature
        self.threshold = threshold
        self.left = left
        self.right = right
        self.leaf = leaf  # leaf id of each node, -1 for internal nodes
        self.n_leaves = int(leaf.max()) + 1

    @classmethod
    def fit(cls, x: np.ndarray, y: np.ndarray, *, n_classes: int, max_depth: int = 10,
            min_leaf: int = 5) -> ActionTree:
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
        return cls(feature_a, np.array(threshold), np.array(left, np.int64), np.array(right, np.int64), leaf)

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
