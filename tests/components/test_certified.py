"""Partition aggregation with a certified radius (components.certified)."""

from __future__ import annotations

import itertools
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from components.certified import (
    VoteWeights,
    VotingPolicy,
    certified_fraction,
    fit_partition_aggregation,
    partition_by_id,
    plurality,
    radius_from_votes,
    subset_of,
)
from components.policies import MLPPolicy
from components.types import N_ACTIONS, OBS_DIM, Trajectory

TINY = {"epochs": 1, "min_updates": 20, "hidden": (8,)}
"""A fit of a fraction of a second: the tests below check logic, never accuracy."""


def constant(action: int) -> MLPPolicy:
    """A policy choosing ``action`` at every state (a linear layer: zero weights, one-hot bias)."""
    b = np.zeros(N_ACTIONS, np.float32)
    b[action] = 1.0
    return MLPPolicy([(np.zeros((OBS_DIM, N_ACTIONS), np.float32), b)])


def switching() -> MLPPolicy:
    """Action 0 where x > 0, action 1 where x < 0 (logits x and -x)."""
    w = np.zeros((OBS_DIM, N_ACTIONS), np.float32)
    w[0, 0], w[0, 1] = 1.0, -1.0
    b = np.full(N_ACTIONS, -10.0, np.float32)
    b[:2] = 0.0
    return MLPPolicy([(w, b)])


def fake_demo(traj_id: int, rng: np.random.Generator, steps: int = 5) -> Trajectory:
    return Trajectory(
        obs=rng.normal(size=(steps + 1, OBS_DIM)),
        acts=rng.integers(0, N_ACTIONS, steps),
        rews=np.zeros(steps),
        id=traj_id,
        seed=0,
        source="test",
    )


def literal_radius(counts: np.ndarray) -> int:
    """The brief's condition, tried r = 0, 1, ... until it fails."""
    a = int(np.argmax(counts))
    r = 0
    while all(
        counts[a] - (r + 1) > counts[b] + (r + 1)
        or (counts[a] - (r + 1) == counts[b] + (r + 1) and a < b)
        for b in range(len(counts))
        if b != a
    ):
        r += 1
    return r


def same_policy(p: MLPPolicy, q: MLPPolicy) -> bool:
    return all(
        x.shape == y.shape and x.tobytes() == y.tobytes()
        for x, y in zip(p.weights().arrays, q.weights().arrays, strict=True)
    )


def policy_of(vote: VotingPolicy, subset: int) -> MLPPolicy:
    return vote.policies[vote.subsets.index(subset)]


# -- the partition


def test_partition_is_disjoint_covering_and_a_function_of_the_id(rng):
    demos = [fake_demo(i, rng) for i in range(0, 300, 3)]
    parts = partition_by_id(demos, 7)
    ids = [t.id for part in parts for t in part]
    assert sorted(ids) == [t.id for t in demos]  # every demo, each once
    assert all(subset_of(t.id, 7) == j for j, part in enumerate(parts) for t in part)
    shuffled = [demos[i] for i in rng.permutation(len(demos))]
    assert [[t.id for t in p] for p in partition_by_id(shuffled, 7)] == [
        [t.id for t in p] for p in parts
    ]
    # the same id with other contents lands in the same subset
    other = [fake_demo(t.id, rng, steps=9) for t in demos]
    assert [[t.id for t in p] for p in partition_by_id(other, 7)] == [
        [t.id for t in p] for p in parts
    ]
    assert all(p == sorted(p) for p in ([t.id for t in part] for part in parts))
    assert partition_by_id(demos, 1) == [sorted(demos, key=lambda t: t.id)]


@pytest.mark.parametrize("k", [0, -3, 2.5, True, "4", None])
def test_k_is_validated(k, rng):
    with pytest.raises(ValueError, match=f"got {k!r}"):
        partition_by_id([fake_demo(0, rng)], k)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=f"got {k!r}"):
        fit_partition_aggregation([fake_demo(0, rng)], k, seed=0, **TINY)  # type: ignore[arg-type]


def test_acting_needs_no_torch_and_the_hash_is_the_same_in_another_process():
    code = (
        "import sys, numpy as np\n"
        "from components.certified import VotingPolicy, subset_of\n"
        "from components.policies import MLPPolicy\n"
        "p = MLPPolicy([(np.zeros((8, 4), np.float32), np.arange(4, dtype=np.float32))])\n"
        "VotingPolicy.from_weights(VotingPolicy([p]).weights()).predict(np.zeros((1, 8)))\n"
        "assert 'torch' not in sys.modules\n"
        "print([subset_of(i, 11) for i in range(50)])\n"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == str([subset_of(i, 11) for i in range(50)])


# -- the vote and its radius


@pytest.mark.parametrize(
    ("actions", "expected"),
    [([2, 2, 1, 1, 3], 1), ([3, 3, 0, 0], 0), ([3], 3), ([1, 2, 3], 1), ([3, 3, 2], 3)],
)
def test_plurality_vote_breaks_ties_towards_the_smaller_action(actions, expected, rng):
    vote = VotingPolicy([constant(a) for a in actions])
    obs = rng.normal(size=(6, OBS_DIM))
    counts = np.bincount(actions, minlength=N_ACTIONS)
    assert np.array_equal(vote.votes(obs), np.tile(counts, (6, 1)))
    assert np.array_equal(vote.predict(obs), np.full(6, expected))
    assert vote.predict(obs).dtype == np.int64


def test_votes_follow_the_state():
    vote = VotingPolicy([constant(0)] * 3 + [switching()] * 2)
    obs = np.zeros((2, OBS_DIM), np.float32)
    obs[:, 0] = [1.0, -1.0]
    assert vote.votes(obs).tolist() == [[5, 0, 0, 0], [3, 2, 0, 0]]
    assert vote.certified_radius(obs).tolist() == [2, 0]


@pytest.mark.parametrize(
    ("counts", "radius"),
    [
        ([5, 0, 0, 0], 2),  # r = 2: 3 > 2; r = 3: 2 < 3
        ([1, 0, 0, 0], 0),
        ([3, 3, 0, 0], 0),  # a tie already, won by the tie-break only
        ([0, 3, 3, 0], 0),
        ([4, 2, 0, 0], 1),  # r = 1: 3 == 3 and the winner 0 < 1 keeps it
        ([2, 4, 0, 0], 0),  # r = 1: 3 == 3 but the runner-up 0 < 1 takes it
        ([0, 0, 0, 7], 3),
        ([0, 0, 0, 6], 2),  # r = 3: 3 == 3, lost to every smaller action
        ([0, 0, 4, 2], 1),
        ([2, 1, 1, 6], 1),
        ([0, 0, 0, 0], 0),  # nobody votes: action 0, certified against nothing
    ],
)
def test_radius_on_hand_built_counts(counts, radius):
    assert radius_from_votes(np.array([counts])).tolist() == [radius]
    assert literal_radius(np.array(counts)) == radius


def test_radius_matches_the_condition_on_random_counts(rng):
    counts = rng.integers(0, 7, size=(500, N_ACTIONS))
    expected = [literal_radius(c) for c in counts]
    assert radius_from_votes(counts).tolist() == expected
    assert np.array_equal(plurality(counts), np.argmax(counts, axis=1))


def test_radius_rejects_bad_counts():
    with pytest.raises(ValueError, match="shape"):
        radius_from_votes(np.array([1, 2, 3]))
    with pytest.raises(ValueError, match=">= 0"):
        radius_from_votes(np.array([[1, -1, 0, 0]]))


@pytest.mark.parametrize(
    ("actions", "k"),
    [
        ([0, 0, 0, 0, 0, 1, 1], 7),  # counts 5, 2: radius 1
        ([0, 0, 0, 1, 1], 5),  # 3, 2: radius 0
        ([1, 1, 1, 0], 5),  # one subset abstains; 1, 3: radius 0
        ([2, 2, 2, 2, 3, 3], 6),  # 4 for action 2, 2 for 3: radius 1 (by the tie-break)
        ([3, 3, 3, 3, 3, 0], 7),  # 5 for 3, 1 for 0, one abstains: radius 1
        ([2, 2, 2, 2, 2], 6),  # unanimous: radius 2
    ],
)
def test_the_certificate_holds_against_every_adversary(actions, k, rng):
    """Every way of poisoning r subsets (each replaced policy voting for any action, or
    the subset left without a policy; an empty subset given one) keeps the vote; r + 1
    subsets of the winner turned to the runner-up change it."""
    obs = rng.normal(size=(1, OBS_DIM))
    honest: dict[int, MLPPolicy | None] = {j: constant(a) for j, a in enumerate(actions)}
    honest.update({j: None for j in range(len(actions), k)})

    def vote_of(pols: dict[int, MLPPolicy | None]) -> int:
        have = {j: p for j, p in pols.items() if p is not None}
        if not have:
            return 0
        vote = VotingPolicy(list(have.values()), subsets=list(have), k=k)
        return int(vote.predict(obs)[0])

    clean = VotingPolicy([constant(a) for a in actions], k=k)
    winner = int(clean.predict(obs)[0])
    (r,) = clean.certified_radius(obs)
    choices: list[MLPPolicy | None] = [None, *(constant(a) for a in range(N_ACTIONS))]
    for changed in itertools.combinations(range(k), int(r)):
        for repl in itertools.product(choices, repeat=int(r)):
            assert vote_of({**honest, **dict(zip(changed, repl, strict=True))}) == winner
    counts = clean.votes(obs)[0]
    runner_up = max((b for b in range(N_ACTIONS) if b != winner), key=lambda b: (counts[b], -b))
    turned = [j for j, a in enumerate(actions) if a == winner][: int(r) + 1]
    assert vote_of({**honest, **{j: constant(runner_up) for j in turned}}) != winner


def test_certified_fraction():
    vote = VotingPolicy([constant(0)] * 3 + [switching()] * 2)
    obs = np.zeros((3, OBS_DIM), np.float32)
    obs[:, 0] = [1.0, -1.0, 2.0]  # radius 2, 0, 2
    assert certified_fraction(vote, obs, 0) == 1.0
    assert certified_fraction(vote, obs, 1) == pytest.approx(2 / 3)
    assert certified_fraction(vote, obs, 2) == pytest.approx(2 / 3)
    assert certified_fraction(vote, obs, 3) == 0.0
    with pytest.raises(ValueError, match="-1"):
        certified_fraction(vote, obs, -1)


def test_voting_policy_checks_its_subsets():
    with pytest.raises(ValueError, match="at least one policy"):
        VotingPolicy([])
    with pytest.raises(ValueError, match="distinct"):
        VotingPolicy([constant(0), constant(1)], subsets=[2, 2], k=3)
    with pytest.raises(ValueError, match="distinct"):
        VotingPolicy([constant(0)], subsets=[3], k=3)
    vote = VotingPolicy([constant(0), constant(1)], subsets=[4, 1], k=6)
    assert vote.abstaining == (0, 2, 3, 5)


# -- fits


def test_fit_is_reproducible_and_independent_of_the_order(heuristic_pool, rng):
    pool = heuristic_pool[:20]
    a = fit_partition_aggregation(pool, 4, seed=7, **TINY)
    b = fit_partition_aggregation(pool, 4, seed=7, **TINY)
    shuffled = fit_partition_aggregation(
        [pool[i] for i in rng.permutation(len(pool))], 4, seed=7, **TINY
    )
    other = fit_partition_aggregation(pool, 4, seed=8, **TINY)
    assert a.weights() == b.weights() == shuffled.weights()
    assert a.weights() != other.weights()
    assert a.subsets == tuple(j for j, p in enumerate(partition_by_id(pool, 4)) if p)


def test_weights_round_trip(heuristic_pool, rng):
    vote = fit_partition_aggregation(heuristic_pool[:12], 5, seed=0, **TINY)
    w = vote.weights()
    assert isinstance(w, VoteWeights)
    again = VotingPolicy.from_weights(pickle.loads(pickle.dumps(w)))
    assert again.weights() == w
    assert (again.subsets, again.k) == (vote.subsets, vote.k)
    obs = np.concatenate([rng.normal(size=(200, OBS_DIM)), heuristic_pool[0].obs])
    assert np.array_equal(again.predict(obs), vote.predict(obs))
    assert np.array_equal(again.certified_radius(obs), vote.certified_radius(obs))
    assert not w.policies[0][0].flags.writeable


def test_untouched_subsets_keep_bit_identical_policies(heuristic_pool):
    """A subset's policy is a function of its own data: poisoning other subsets, emptying
    them or filling an empty one leaves it bit for bit as it was (what the certificate needs
    of the stacked trainer), for full minibatches and for subsets smaller than one (the
    100-step demonstrations: there, stacking subsets of different sizes together changes
    the rounding, and this test fails)."""
    for demos in (
        heuristic_pool[:20],
        [
            t.replace(obs=t.obs[:101], acts=t.acts[:100], rews=t.rews[:100])
            for t in heuristic_pool[:20]
        ],
    ):
        parts = partition_by_id(demos, 16)
        clean = fit_partition_aggregation(demos, 16, seed=3, **TINY)
        victim = clean.subsets[0]
        flip = {t.id for t in parts[victim]}
        poisoned = [t.replace(acts=3 - t.acts) if t.id in flip else t for t in demos]
        # a long demonstration inserted into an empty subset (when there is one)
        new_id = next(i for i in range(10_000, 20_000) if subset_of(i, 16) in clean.abstaining)
        long = heuristic_pool[-1]
        inserted = long.replace(
            obs=np.concatenate([long.obs[:-1]] * 3 + [long.obs[-1:]]),
            acts=np.tile(long.acts, 3),
            rews=np.tile(long.rews, 3),
            id=new_id,
        )
        kept = [t for t in demos if subset_of(t.id, 16) in clean.subsets[:3]]
        for variant in ([*poisoned, inserted], kept):
            fit = fit_partition_aggregation(variant, 16, seed=3, **TINY)
            for j in (set(fit.subsets) & set(clean.subsets)) - {victim}:
                assert same_policy(policy_of(fit, j), policy_of(clean, j)), j
        assert not same_policy(
            policy_of(fit_partition_aggregation(poisoned, 16, seed=3, **TINY), victim),
            policy_of(clean, victim),
        )


def test_poisoning_r_subsets_keeps_every_vote_of_radius_r(heuristic_pool):
    """Every action of the demonstrations of one (then two) of k = 5 subsets flipped: the
    vote at every state of radius >= 1 (then >= 2) stays."""
    demos = heuristic_pool
    obs = np.concatenate([t.obs for t in demos])
    clean = fit_partition_aggregation(demos, 5, seed=1, **TINY)
    radius, action = clean.certified_radius(obs), clean.predict(obs)
    parts = partition_by_id(demos, 5)
    for n_poisoned in (1, 2):
        flip = {t.id for part in parts[:n_poisoned] for t in part}
        poisoned = [t.replace(acts=3 - t.acts) if t.id in flip else t for t in demos]
        after = fit_partition_aggregation(poisoned, 5, seed=1, **TINY).predict(obs)
        safe = radius >= n_poisoned
        assert safe.any()  # not vacuous
        assert np.array_equal(after[safe], action[safe])


def test_empty_subsets_abstain_and_extra_trajectories_fill_them(heuristic_pool):
    demos, extra = heuristic_pool[:3], heuristic_pool[30:32]
    vote = fit_partition_aggregation(demos, 16, seed=0, **TINY)
    assert set(vote.subsets) == {subset_of(t.id, 16) for t in demos}
    assert len(vote.abstaining) == 16 - len(vote.subsets)
    filled = fit_partition_aggregation(demos, 16, seed=0, extra=extra, **TINY)
    assert filled.subsets == tuple(range(16)) and filled.abstaining == ()
    # a subset of extra alone is the same fit whatever else the other subsets hold
    only_extra = fit_partition_aggregation([], 16, seed=0, extra=extra, **TINY)
    empty = vote.abstaining[0]
    assert same_policy(policy_of(filled, empty), policy_of(only_extra, empty))
    with pytest.raises(ValueError, match="nothing to fit"):
        fit_partition_aggregation([], 4, seed=0, **TINY)
