"""A certified baseline learner: behaviour cloning by partition aggregation, with a
per-state certified radius.

The method follows the per-state action certification of COPA (Wu et al., "COPA:
Certifying Robust Policies for Offline Reinforcement Learning against Poisoning Attacks",
ICLR 2022), which carries deep partition aggregation (Levine & Feizi, "Deep Partition
Aggregation: Provable Defenses against General Poisoning Attacks", ICLR 2021) over to
offline RL:

1. Each demonstration goes to one of ``k`` disjoint subsets, chosen by a deterministic hash
   (sha256) of its id alone, so that which subset a trajectory lands in depends neither on
   the other demonstrations nor on their order, nor on the process (Python's ``hash`` is
   salted per process and is not used).
2. One behaviour-cloning policy is fitted per subset, from a seed derived from the fit's
   seed and the subset index, on that subset's demonstrations only (sorted by id, so a
   subset's policy is a function of the set of its demonstrations). A subset that receives
   no demonstration gets no policy: it abstains.
3. At a state the policies vote; the action played is the plurality action, a tie going
   to the smallest action index.

An adversary who inserts, deletes or alters one demonstration touches one subset, hence
changes at most one policy and at most one vote: it can move a vote from the winner ``a``
to another action ``b`` (the winner's count falls by one and ``b``'s rises by one), or
add or remove a single vote (which moves the margin by one only). With ``n_a`` votes for
the winner and ``n_b`` for ``b``, the vote therefore survives ``r`` poisoned
demonstrations iff for every ``b != a`` either ``n_a - r > n_b + r`` or
``n_a - r == n_b + r`` and ``a < b``; the largest such ``r`` is

    r = min over b != a of floor((n_a - n_b - [b < a]) / 2),

the certified radius (:func:`radius_from_votes`). It holds for the policy as trained
here only if a subset's fitted policy does not depend on the other subsets' data. The
stacked trainer (:func:`components.training.train_bc_many`) keeps the parameters of its
policies apart but pads their minibatches to one size, which changes the rounding of a
small subset's fit; :func:`fit_partition_aggregation` therefore stacks only subsets of the
same minibatch size, and ``tests/components/test_certified.py`` checks that an untouched
subset's weights are bit-identical whatever the other subsets hold. Only COPA's per-state
certificate is implemented (not its cumulative-reward bounds nor its temporal
aggregation variants).

``extra`` trusted trajectories, when given, are added to every subset (so no subset
abstains); they are not counted as poisonable. The paper-style baseline uses the
demonstrations alone (the default).

Acting needs only numpy (:class:`VotingPolicy`); torch is imported by the fit alone, so an
evaluator that receives :class:`VoteWeights` never imports it.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Sequence

import numpy as np

from components.policies import MLPPolicy, MLPWeights, PolicyWeights, stack_transitions
from components.types import N_ACTIONS, OBS_DIM, Trajectory

__all__ = [
    "BATCH_SIZE",
    "VoteWeights",
    "VotingPolicy",
    "certified_fraction",
    "check_k",
    "fit_partition_aggregation",
    "partition_by_id",
    "plurality",
    "radius_from_votes",
    "subset_of",
    "subset_seed",
]


BATCH_SIZE = 512
"""Minibatch size of every subset's behaviour cloning (``train_bc``'s default)."""


def check_k(k: object) -> int:
    """``k`` as an int, or a one-line ValueError unless it is an integer >= 1."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or int(k) < 1:
        raise ValueError(f"k (the number of subsets) must be an integer >= 1, got {k!r}")
    return int(k)


def subset_of(traj_id: int, k: int) -> int:
    """The subset in [0, k) of the demonstration with id ``traj_id``: sha256 of the id's
    decimal digits, its first eight bytes read as an unsigned integer, modulo ``k``."""
    k = check_k(k)
    digest = hashlib.sha256(str(int(traj_id)).encode("ascii")).digest()
    return int.from_bytes(digest[:8], "big") % k


def partition_by_id(demos: Sequence[Trajectory], k: int) -> list[list[Trajectory]]:
    """The ``k`` disjoint subsets of ``demos`` by :func:`subset_of` their id, each sorted by
    id (a stable sort: demonstrations sharing an id keep their order)."""
    k = check_k(k)
    out: list[list[Trajectory]] = [[] for _ in range(k)]
    for t in sorted(demos, key=lambda t: t.id):
        out[subset_of(t.id, k)].append(t)
    return out


def subset_seed(seed: int, subset: int) -> int:
    """The training seed of subset ``subset``'s policy in a fit seeded by ``seed``
    (a 32-bit word of numpy's SeedSequence over the pair: distinct pairs, unrelated seeds)."""
    return int(np.random.SeedSequence((int(seed), int(subset))).generate_state(1)[0])


def plurality(votes: np.ndarray) -> np.ndarray:
    """int64 (n,): the most voted action of each row of ``votes`` (n, actions), a tie going
    to the smallest action index."""
    return np.argmax(np.asarray(votes), axis=1).astype(np.int64)


def radius_from_votes(votes: np.ndarray) -> np.ndarray:
    """int64 (n,): the certified radius of each row of vote counts ``votes`` (n, actions):
    the largest r such that r changed votes cannot change the plurality action (see the
    module docstring): min over b != a of floor((n_a - n_b - [b < a]) / 2)."""
    v = np.asarray(votes, np.int64)
    if v.ndim != 2 or v.shape[1] < 2:
        raise ValueError(f"votes must have shape (n, actions >= 2), got {v.shape}")
    if (v < 0).any():
        raise ValueError("vote counts must be >= 0")
    a = plurality(v)
    rows = np.arange(len(v))
    gap = v[rows, a][:, None] - v
    # a runner-up with a smaller index than the winner wins ties: it needs one vote fewer
    ahead = np.arange(v.shape[1])[None, :] < a[:, None]
    r = (gap - ahead) // 2
    r[rows, a] = np.iinfo(np.int64).max
    return r.min(axis=1)


def _check_subsets(subsets: Sequence[int], k: int, n_policies: int) -> tuple[int, ...]:
    subs = tuple(int(s) for s in subsets)
    if len(subs) != n_policies:
        raise ValueError(f"need one subset index per policy, got {len(subs)} for {n_policies}")
    if len(set(subs)) != len(subs) or any(not 0 <= s < k for s in subs):
        raise ValueError(f"subset indices must be distinct and in [0, {k}), got {subs}")
    return subs


@dataclasses.dataclass(frozen=True, eq=False)
class VoteWeights(PolicyWeights):
    """A :class:`VotingPolicy` as plain arrays, for an evaluator in another process."""

    policies: tuple[tuple[np.ndarray, ...], ...]
    """Each voting policy's flat [W0, b0, W1, b1, ...] (``MLPPolicy.weights``), float32,
    read-only."""
    subsets: tuple[int, ...]
    """The subset each policy was fitted on, distinct, in [0, k)."""
    k: int
    """The number of subsets; those without a policy abstain."""

    def __post_init__(self) -> None:
        pols = []
        for arrays in self.policies:
            frozen = []
            for a in arrays:
                arr = np.array(a, dtype=np.float32, copy=True)
                arr.setflags(write=False)
                frozen.append(arr)
            pols.append(tuple(frozen))
        if not pols:
            raise ValueError("a vote needs at least one policy")
        object.__setattr__(self, "policies", tuple(pols))
        object.__setattr__(self, "k", check_k(self.k))
        object.__setattr__(self, "subsets", _check_subsets(self.subsets, self.k, len(pols)))

    def __eq__(self, other: object) -> bool:
        """Bit-exact: same k, subsets, and every array of the same shape and bytes."""
        if not isinstance(other, VoteWeights):
            return NotImplemented
        return (
            self.k == other.k
            and self.subsets == other.subsets
            and len(self.policies) == len(other.policies)
            and all(
                len(p) == len(q)
                and all(
                    a.shape == b.shape and a.tobytes() == b.tobytes()
                    for a, b in zip(p, q, strict=True)
                )
                for p, q in zip(self.policies, other.policies, strict=True)
            )
        )

    __hash__ = None  # pyright: ignore[reportAssignmentType]  # holds arrays: unhashable

    def policy(self, name: str = "copa") -> VotingPolicy:
        return VotingPolicy(
            [
                MLPWeights(a).policy(name=f"vote_{s}")
                for a, s in zip(self.policies, self.subsets, strict=True)
            ],
            subsets=self.subsets,
            k=self.k,
            name=name,
        )


class VotingPolicy:
    """The plurality vote of one MLP policy per non-empty subset (ties: smallest action)."""

    def __init__(
        self,
        policies: Sequence[MLPPolicy],
        *,
        subsets: Sequence[int] | None = None,
        k: int | None = None,
        name: str = "copa",
    ) -> None:
        """``subsets``: the subset of each policy (default 0, 1, ...); ``k``: the number of
        subsets (default one per policy)."""
        self.policies = list(policies)
        if not self.policies:
            raise ValueError("a vote needs at least one policy")
        self.k = check_k(len(self.policies) if k is None else k)
        subs = range(len(self.policies)) if subsets is None else subsets
        self.subsets = _check_subsets(subs, self.k, len(self.policies))
        self.name = name

    @property
    def abstaining(self) -> tuple[int, ...]:
        """The subsets without a policy (no data)."""
        have = set(self.subsets)
        return tuple(s for s in range(self.k) if s not in have)

    def votes(self, obs: np.ndarray) -> np.ndarray:
        """int64 (n, 4): how many policies choose each action at each state."""
        obs = np.atleast_2d(np.asarray(obs, np.float32))
        if obs.shape[1] != OBS_DIM:
            raise ValueError(f"obs must have {OBS_DIM} columns, got shape {obs.shape}")
        counts = np.zeros((len(obs), N_ACTIONS), np.int64)
        rows = np.arange(len(obs))
        for pol in self.policies:
            np.add.at(counts, (rows, pol.predict(obs)), 1)
        return counts

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """int64 (n,): the plurality action at each state, ties to the smaller index."""
        return plurality(self.votes(obs))

    def certified_radius(self, obs: np.ndarray) -> np.ndarray:
        """int64 (n,): at each state, the number of poisoned demonstrations the voted
        action is certified against (:func:`radius_from_votes`)."""
        return radius_from_votes(self.votes(obs))

    def weights(self) -> VoteWeights:
        return VoteWeights(
            policies=tuple(p.weights().arrays for p in self.policies),
            subsets=self.subsets,
            k=self.k,
        )

    @classmethod
    def from_weights(cls, weights: VoteWeights, name: str = "copa") -> VotingPolicy:
        """The policy of ``weights`` (:meth:`VoteWeights.policy`)."""
        return weights.policy(name)


def certified_fraction(policy: VotingPolicy, obs: np.ndarray, r: int) -> float:
    """The fraction of the states ``obs`` whose certified radius is at least ``r``."""
    if int(r) < 0:
        raise ValueError(f"radius r must be >= 0, got {r!r}")
    radius = policy.certified_radius(obs)
    if len(radius) == 0:
        raise ValueError("need at least one state")
    return float(np.mean(radius >= int(r)))


def fit_partition_aggregation(
    demos: Sequence[Trajectory],
    k: int,
    *,
    seed: int,
    epochs: int = 30,
    min_updates: int = 600,
    hidden: Sequence[int] = (64, 64),
    extra: Sequence[Trajectory] = (),
    name: str = "copa",
) -> VotingPolicy:
    """Partition ``demos`` by id into ``k`` subsets (:func:`partition_by_id`) and fit one
    behaviour-cloning policy per non-empty subset, subset j's from :func:`subset_seed`
    (seed, j) on its own data alone (stacked as one model,
    :func:`~components.training.train_bc_many`, with the subsets of the same minibatch
    size: usually all of them), with ``epochs``, ``min_updates`` and ``hidden`` as in
    :func:`~components.training.train_bc`. ``extra`` trusted trajectories join every
    subset (then none abstains); the default, none, is the paper's baseline.
    Deterministic for a given seed and set of demonstrations (their order is irrelevant)."""
    from components.training import train_bc_many  # torch: for the fit only

    k = check_k(k)
    extra = sorted(extra, key=lambda t: t.id)
    parts = [part + extra for part in partition_by_id(demos, k)]
    subsets = [j for j, part in enumerate(parts) if part]
    if not subsets:
        raise ValueError("nothing to fit: no demonstrations and no extra trajectories")
    data = {j: stack_transitions(parts[j]) for j in subsets}
    # subsets stacked together pad their minibatches to the largest one's size, which
    # changes the rounding of the padded reductions: stack only subsets whose minibatch
    # size (all their samples, or BATCH_SIZE) is the same, so that a subset's policy is a
    # function of its own data alone
    groups: dict[int, list[int]] = {}
    for j in subsets:
        groups.setdefault(min(len(data[j][1]), BATCH_SIZE), []).append(j)
    fitted: dict[int, MLPPolicy] = {}
    for group in groups.values():
        pols = train_bc_many(
            [data[j] for j in group],
            [None] * len(group),
            seeds=[subset_seed(seed, j) for j in group],
            hidden=hidden,
            epochs=epochs,
            batch_size=BATCH_SIZE,
            min_updates=min_updates,
            names=[f"vote_{j}" for j in group],
        )
        fitted.update(zip(group, pols, strict=True))
    policies = [fitted[j] for j in subsets]
    return VotingPolicy(policies, subsets=subsets, k=k, name=name)
