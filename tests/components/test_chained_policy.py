"""The per-partition policies chained as options (components.chained_policy)."""

import numpy as np

from components.chained_policy import ChainedPolicy


def test_chained_policy_uses_partition_policies(learner, rng):
    pol = learner.policy
    obs = rng.normal(size=(64, 8)).astype(np.float32)
    part = pol.partition_of(obs)
    acts = pol.predict(obs)
    for i, p in enumerate(pol.policies):
        sel = part == i
        if sel.any():
            assert np.array_equal(acts[sel], p.predict(obs[sel]))
    again = ChainedPolicy.from_weights(pol.weights())
    assert np.array_equal(again.predict(obs), acts)
