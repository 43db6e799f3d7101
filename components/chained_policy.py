"""The per-partition policies Pi_i chained as options, selected by partition from the state.

The chained policy runs Pi_i as an option whose initiation set is the set of states a
selector network, trained on T_C's states labelled with their partition index, assigns to
partition i; an option terminates when the selector assigns the state to another
partition. The running policy therefore knows its partition from the state
alone: no step counter, so it needs no knowledge of the episode's length and works
on any batch of states.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from components.policies import MLPPolicy, MLPWeights, PolicyWeights

__all__ = ["ChainedPolicy", "ChainedWeights"]


@dataclasses.dataclass(frozen=True)
class ChainedWeights(PolicyWeights):
    """A :class:`ChainedPolicy`'s weights: its selector's and each Pi_i's, in partition
    order (equality: bit-exact, as :class:`~components.policies.MLPWeights`')."""

    selector: MLPWeights
    policies: tuple[MLPWeights, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "policies", tuple(self.policies))

    def policy(self, name: str = "chained") -> ChainedPolicy:
        return ChainedPolicy(self.selector.policy(), [p.policy() for p in self.policies], name)

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """Every array: the selector's, then Pi_0's, Pi_1's, ..."""
        return tuple(a for w in (self.selector, *self.policies) for a in w.arrays)


class ChainedPolicy:
    """Per-partition policies Pi_i chained as options, selected by partition from the state."""

    def __init__(
        self, selector: MLPPolicy, policies: Sequence[MLPPolicy], name: str = "chained"
    ) -> None:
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

    def weights(self) -> ChainedWeights:
        """The selector's and every Pi_i's weights: plain numpy arrays, no Python objects."""
        return ChainedWeights(self.selector.weights(), tuple(p.weights() for p in self.policies))

    @classmethod
    def from_weights(cls, weights: ChainedWeights, name: str = "chained") -> ChainedPolicy:
        """The policy of ``weights`` (:meth:`ChainedWeights.policy`)."""
        return weights.policy(name)
