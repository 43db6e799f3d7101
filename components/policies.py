"""Learned policies: a small MLP acting greedily, as numpy arrays, and the typed records of
a learned policy's weights.

Acting uses a numpy forward pass on the weights, which is several times faster than torch
for the tiny batches of an evaluation loop and lets a policy travel between processes as a
handful of numpy arrays in a frozen record (``weights()``: :class:`MLPWeights`, and for the
other kinds :class:`~components.chained_policy.ChainedWeights` and
:class:`~components.certified.VoteWeights`, all :class:`PolicyWeights`), never as a pickled
policy. A process that only acts (an evaluator) never imports torch; the training is in
:mod:`components.training`.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from components.types import OBS_DIM, Trajectory

if TYPE_CHECKING:
    from components.env import Policy

__all__ = ["MLPPolicy", "MLPWeights", "PolicyWeights", "same_arrays", "stack_transitions"]


class PolicyWeights(abc.ABC):
    """A learned policy's weights as plain numpy arrays in a frozen record: what a learner
    actor sends an evaluator. Each kind rebuilds its own policy (:meth:`policy`)."""

    @abc.abstractmethod
    def policy(self) -> Policy:
        """The policy these weights are of (acting exactly as the one they were read from)."""


def same_arrays(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> bool:
    """Bit-exact: as many arrays, each of the same shape, dtype and bytes."""
    return len(a) == len(b) and all(
        x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()
        for x, y in zip(a, b, strict=True)
    )


@dataclasses.dataclass(frozen=True, eq=False)
class MLPWeights(PolicyWeights):
    """One :class:`MLPPolicy`'s weights: the flat [W0, b0, W1, b1, ...] of float32 arrays
    (the policy's own arrays, not copied)."""

    arrays: tuple[np.ndarray, ...]

    def __post_init__(self) -> None:
        if len(self.arrays) % 2:
            raise ValueError(
                f"expected pairs of (weight, bias) arrays, got {len(self.arrays)} arrays"
            )
        object.__setattr__(self, "arrays", tuple(self.arrays))

    def policy(self, name: str = "bc") -> MLPPolicy:
        a = self.arrays
        return MLPPolicy([(a[i], a[i + 1]) for i in range(0, len(a), 2)], name=name)

    def __eq__(self, other: object) -> bool:
        """Bit-exact (:func:`same_arrays`)."""
        if not isinstance(other, MLPWeights):
            return NotImplemented
        return same_arrays(self.arrays, other.arrays)

    __hash__ = None  # pyright: ignore[reportAssignmentType]  # holds arrays: unhashable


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

    def weights(self) -> MLPWeights:
        """The weights as a record: the flat [W0, b0, W1, b1, ...] of float32 arrays."""
        return MLPWeights(tuple(a for wb in self.layers for a in wb))

    @classmethod
    def from_weights(cls, weights: MLPWeights, name: str = "bc") -> MLPPolicy:
        """The policy of ``weights`` (:meth:`MLPWeights.policy`)."""
        return weights.policy(name)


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
