import numpy as np
import pytest

from components.policies import MLPPolicy, stack_transitions
from components.training import to_torch, train_bc


def test_bc_imitates_the_expert(heuristic_pool):
    obs, acts, w = stack_transitions(heuristic_pool)
    pol = train_bc(obs, acts, w, seed=0, epochs=10)
    agree = np.mean(pol.predict(obs) == acts)
    assert agree > 0.85


def test_bc_is_deterministic(heuristic_pool):
    obs, acts, w = stack_transitions(heuristic_pool[:10])
    a = train_bc(obs, acts, w, seed=1, epochs=2)
    b = train_bc(obs, acts, w, seed=1, epochs=2)
    c = train_bc(obs, acts, w, seed=2, epochs=2)
    assert all(
        np.array_equal(x, y) for x, y in zip(a.weights().arrays, b.weights().arrays, strict=True)
    )
    assert not np.array_equal(a.weights().arrays[0], c.weights().arrays[0])


def test_sample_weights_matter(rng):
    obs = rng.normal(size=(400, 8)).astype(np.float32)
    acts = np.where(np.arange(400) % 2 == 0, 1, 2)
    w = np.where(acts == 1, 1.0, 0.0)  # only action 1 counts
    pol = train_bc(obs, acts, w, seed=0, epochs=20)
    assert np.mean(pol.predict(obs) == 1) > 0.95


def test_numpy_forward_matches_torch(heuristic_pool, rng):
    import torch

    obs, acts, w = stack_transitions(heuristic_pool[:5])
    pol = train_bc(obs, acts, w, seed=0, epochs=1)
    x = rng.normal(size=(50, 8)).astype(np.float32)
    with torch.no_grad():
        ref = to_torch(pol)(torch.from_numpy(x)).numpy()
    assert np.allclose(pol.logits(x), ref, atol=1e-5)
    again = MLPPolicy.from_weights(pol.weights())
    assert np.array_equal(again.predict(x), pol.predict(x))


def test_stacked_training_is_independent_runs():
    """Policies trained together as one stacked model do not interact: each equals the
    same policy trained alone (same seed, data and number of steps), up to float rounding."""
    from components.training import train_bc_stacked

    rng = np.random.default_rng(0)
    data, inits = [], []
    for k, n in enumerate((700, 1300, 90)):
        x = rng.normal(size=(n, 8)).astype(np.float32)
        y = ((x[:, 0] > 0) + 2 * (x[:, 1] > 0)).astype(np.int64)
        w = rng.choice([0.0, 0.25, 1.0], size=n).astype(np.float32)
        data.append((x, y, w))
        inits.append(train_bc(x, y, seed=k, epochs=1, min_updates=1, hidden=(16,)))
    together = train_bc_stacked(data, inits, seeds=[5, 6, 7], updates=30)
    for j in range(3):
        (alone,) = train_bc_stacked([data[j]], [inits[j]], seeds=[5 + j], updates=30)
        for a, b in zip(together[j].weights().arrays, alone.weights().arrays, strict=True):
            np.testing.assert_allclose(a, b, atol=2e-5)
        assert not np.allclose(together[j].weights().arrays[0], inits[j].weights().arrays[0])


def test_stacked_training_ignores_zero_weight_samples():
    from components.training import train_bc_stacked

    rng = np.random.default_rng(1)
    x = rng.normal(size=(400, 8)).astype(np.float32)
    y = (x[:, 0] > 0).astype(np.int64)
    w = np.ones(400, np.float32)
    init = train_bc(x, y, seed=0, epochs=1, min_updates=1, hidden=(16,))
    noise_x = rng.normal(size=(300, 8)).astype(np.float32)
    padded = (
        np.concatenate([x, noise_x]),
        np.concatenate([y, np.full(300, 3)]),
        np.concatenate([w, np.zeros(300, np.float32)]),
    )
    (a,) = train_bc_stacked([(x, y, w)], [init], seeds=[3], updates=20)
    (b,) = train_bc_stacked([padded], [init], seeds=[3], updates=20)
    for p, q in zip(a.weights().arrays, b.weights().arrays, strict=True):
        np.testing.assert_allclose(p, q, atol=2e-5)


@pytest.mark.parametrize("with_init", [False, True])
def test_stacked_fits_equal_one_train_bc_each(heuristic_pool, with_init):
    """train_bc_many runs train_bc's schedule (epochs, minimum updates, seeded minibatches,
    Adam) for every data set in one stacked model: the same policies up to rounding, also
    for data sets of different sizes (different step counts) and one with no positive
    weight (returned unchanged)."""
    from components.training import train_bc_many

    data = [stack_transitions(heuristic_pool[k : k + 2 + k]) for k in range(3)]
    o, a, w = data[1]
    data[1] = (o, a, np.where(np.arange(len(w)) % 3 == 0, 0.25, 1.0).astype(np.float32))
    o, a, w = data[2]
    data.append((o[:10], a[:10], np.zeros(10, np.float32)))
    inits = (
        [train_bc(*data[0], seed=9, epochs=1, min_updates=1) for _ in data]
        if with_init
        else [None] * len(data)
    )
    kw = dict(epochs=2, min_updates=30, hidden=(16,))
    ref = [train_bc(o, a, w, seed=100 + k, init=inits[k], **kw) for k, (o, a, w) in enumerate(data)]
    got = train_bc_many(data, inits, seeds=[100 + k for k in range(len(data))], **kw)
    assert len({len(d[1]) for d in data[:3]}) == 3  # three different step counts
    for r, g in zip(ref, got, strict=True):
        for x, y in zip(r.weights().arrays, g.weights().arrays, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-5)
    if with_init:  # nothing to learn from: the start policy itself
        for x, y in zip(got[3].weights().arrays, inits[3].weights().arrays, strict=True):
            np.testing.assert_array_equal(x, y)


def test_each_kind_of_weights_rebuilds_a_policy_acting_the_same(heuristic_pool, learner):
    """An MLP's, a chained policy's and a vote's weights, pickled as Ray sends them to an
    evaluator, rebuild (``.policy()``) a policy of the same kind that takes the same action
    at every state of real LunarLander episodes."""
    import pickle

    from components.certified import VoteWeights, VotingPolicy, fit_partition_aggregation
    from components.chained_policy import ChainedPolicy, ChainedWeights
    from components.policies import MLPWeights, PolicyWeights

    obs = np.concatenate([t.obs for t in heuristic_pool[10:20]])
    mlp = train_bc(*stack_transitions(heuristic_pool[:10]), seed=0, epochs=1, min_updates=20)
    vote = fit_partition_aggregation(
        heuristic_pool[:12], 3, seed=0, epochs=1, min_updates=20, hidden=(8,)
    )
    kinds = [
        (mlp, MLPWeights, MLPPolicy),
        (learner.policy, ChainedWeights, ChainedPolicy),
        (vote, VoteWeights, VotingPolicy),
    ]
    for policy, record, kind in kinds:
        w = policy.weights()
        assert isinstance(w, record) and isinstance(w, PolicyWeights)
        sent = pickle.loads(pickle.dumps(w))
        assert sent == w
        again = sent.policy()
        assert type(again) is kind
        assert np.array_equal(again.predict(obs), policy.predict(obs))
        assert again.weights() == w
    # every array travels (the selector's and each partition policy's, in order)
    chained = learner.policy.weights()
    assert len(chained.policies) == len(learner.policy.policies)
    want = [
        a for p in (learner.policy.selector, *learner.policy.policies) for a in p.weights().arrays
    ]
    assert all(x is y for x, y in zip(chained.arrays, want, strict=True))
    with pytest.raises(ValueError, match="pairs"):
        MLPWeights(mlp.weights().arrays[:-1])
