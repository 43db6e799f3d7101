"""The per-partition policies Pi_i chained as options, selected by partition from the state.

The chained policy runs Pi_i as an option whose initiation set is the set of states a
selector network, trained on T_C's states labelled with their partition index, assigns to
partition i; an option terminates when the selector assigns the state to another
partition. The running policy therefore knows its partition from the state
alone: no step counter, so it needs no knowledge of the episode's length and works
on any batch of states.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from components.policies import MLPPolicy

__all__ = ["ChainedPolicy"]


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

    def weights(self) -> list[list[np.ndarray]]:
        """[selector weights, Pi_0 weights, ...]: plain numpy arrays, no Python objects."""
        return [self.selector.weights()] + [p.weights() for p in self.policies]

    @classmethod
    def from_weights(
        cls, arrays: Sequence[Sequence[np.ndarray]], name: str = "chained"
    ) -> ChainedPolicy:
        return cls(
            MLPPolicy.from_weights(arrays[0]),
            [MLPPolicy.from_weights(a) for a in arrays[1:]],
            name=name,
        )
