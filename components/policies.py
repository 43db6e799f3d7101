"""Learned policies: a small MLP acting greedily, as numpy arrays.

Acting uses a numpy forward pass on the weights, which is several times faster than torch
for the tiny batches of an evaluation loop and lets a policy travel between processes as a
handful of numpy arrays (``weights()``), never as a pickled Python object. A process that
only acts (an evaluator) never imports torch; the training is in :mod:`components.training`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from components.types import OBS_DIM, Trajectory

__all__ = ["MLPPolicy", "stack_transitions"]


class MLPPolicy:
    """Greedy policy of an MLP ``obs -> logits`` with tanh hidden layers."""

    def __init__(self, layers: Sequence[tuple[np.ndarray, np.ndarray]], name: str = "bc") -> None:
        self.layers = [(np.asarray(w, np.float32), np.asarray(b, np.float32)) for w, b in layers]
        if self.layers[0][0].shape[0] != OBS_DIM:
            raise ValueError(
                f"policy weights must take {OBS_DIM} inputs, got {self.layers[0][0].shape[0]}"
            )
        for (w1, _), (w2, b2) in zip(self.layers, self.layers[1:], strict=False):
            if w1.shape[1] != w2.shape[0] or b2.shape != (w2.shape[1],):
                raise ValueError("policy weight shapes do not chain")
        self.name = name

    def logits(self, obs: np.ndarray) -> np.ndarray:
        h = np.atleast_2d(np.asarray(obs, np.float32))
        for w, b in self.layers[:-1]:
            h = np.tanh(h @ w + b)
        w, b = self.layers[-1]
        return h @ w + b

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return np.argmax(self.logits(obs), axis=1).astype(np.int64)

    def weights(self) -> list[np.ndarray]:
        """Flat list [W0, b0, W1, b1, ...] of float32 arrays."""
        return [a for wb in self.layers for a in wb]

    @classmethod
    def from_weights(cls, arrays: Sequence[np.ndarray], name: str = "bc") -> MLPPolicy:
        if len(arrays) % 2:
            raise ValueError(f"expected pairs of (weight, bias) arrays, got {len(arrays)} arrays")
        return cls([(arrays[i], arrays[i + 1]) for i in range(0, len(arrays), 2)], name=name)


def stack_transitions(
    trajs: Sequence[Trajectory], weights: Sequence[float] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(obs, acts, sample weights) of all steps of ``trajs`` (last observation dropped)."""
    if not trajs:
        return (np.zeros((0, OBS_DIM), np.float32), np.zeros(0, np.int64), np.zeros(0, np.float32))
    obs = np.concatenate([t.obs[:-1] for t in trajs])
    acts = np.concatenate([t.acts for t in trajs])
    w = (
        np.ones(len(acts), np.float32)
        if weights is None
        else np.concatenate(
            [np.full(len(t), float(b), np.float32) for t, b in zip(trajs, weights, strict=True)]
        )
    )
    return obs, acts, w
