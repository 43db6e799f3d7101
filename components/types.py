"""Records that cross a boundary (actor, file, viewer).

Every record is a frozen dataclass. Arrays are converted to a fixed dtype, checked for
shape in ``__post_init__`` and made read-only, so a record can be shared between threads,
actors and files without defensive copies.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, cast

import numpy as np

__all__ = [
    "MATCH_EVENTS",
    "N_ACTIONS",
    "OBS_DIM",
    "EvalEpisode",
    "EvalStats",
    "MatchEvent",
    "Modification",
    "PartitionDecision",
    "RoundOutcome",
    "Trajectory",
    "Verdict",
    "bootstrap_ci",
    "partition_bounds",
]

OBS_DIM = 8
"""LunarLander observation size: x, y, vx, vy, angle, angular velocity, two leg contacts."""
N_ACTIONS = 4
"""Discrete LunarLander actions: 0 no-op, 1 fire left engine, 2 main engine, 3 right engine."""


def partition_bounds(length: int, n: int) -> np.ndarray:
    """Step boundaries of ``n`` equal partitions of a ``length``-step trajectory, shape (n + 1,)."""
    if n < 1:
        raise ValueError(f"number of partitions must be >= 1, got {n}")
    if n > length:
        raise ValueError(
            f"cannot cut a {length}-step trajectory into {n} partitions: N exceeds the shortest trajectory"
        )
    return (np.arange(n + 1, dtype=np.int64) * length) // n


def _frozen_array(obj: Any, name: str, value: Any, dtype: Any, ndim: int) -> np.ndarray:
    arr = np.array(value, dtype=dtype, copy=True)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    arr.setflags(write=False)
    object.__setattr__(obj, name, arr)
    return arr


def _arrays_equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and a.tobytes() == b.tobytes()
        )
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


class BitExactRecord:
    """Bit-exact equality for records holding arrays (dataclass ``eq`` cannot compare them)."""

    def __eq__(self, other: object) -> bool:
        if type(self) is not type(other):
            return NotImplemented
        return all(
            _arrays_equal(getattr(self, f.name), getattr(other, f.name))
            for f in dataclasses.fields(cast(Any, self))  # every subclass is a dataclass
        )

    __hash__ = None  # pyright: ignore[reportAssignmentType]  # records with arrays are unhashable


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory(BitExactRecord):
    """One episode of (state, action, reward), as an expert demonstrates it."""

    obs: np.ndarray
    """Observations, float32, shape (T + 1, 8): the state before each action and the last state."""
    acts: np.ndarray
    """Actions, int64, shape (T,), each in {0, 1, 2, 3}."""
    rews: np.ndarray
    """Rewards, float32, shape (T,)."""
    id: int
    """Identifier, unique within a run's pool of trajectories."""
    seed: int
    """Seed of the environment reset that produced the episode."""
    source: str
    """What produced it, e.g. ``heuristic`` or ``sb3:dqn``."""
    terminated: bool = True
    """True when the episode ended by landing or crashing, False when cut by the time limit."""

    def __post_init__(self) -> None:
        obs = _frozen_array(self, "obs", self.obs, np.float32, 2)
        acts = _frozen_array(self, "acts", self.acts, np.int64, 1)
        rews = _frozen_array(self, "rews", self.rews, np.float32, 1)
        if obs.shape[1] != OBS_DIM:
            raise ValueError(f"obs must have {OBS_DIM} columns, got shape {obs.shape}")
        if len(acts) < 1:
            raise ValueError("a trajectory needs at least one step")
        if len(obs) != len(acts) + 1:
            raise ValueError(
                f"expected one more observation than actions, got {len(obs)} and {len(acts)}"
            )
        if len(rews) != len(acts):
            raise ValueError(f"expected one reward per action, got {len(rews)} and {len(acts)}")
        if acts.min() < 0 or acts.max() >= N_ACTIONS:
            raise ValueError(f"actions must be in [0, {N_ACTIONS}), got {acts.min()}..{acts.max()}")
        object.__setattr__(self, "id", int(self.id))
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "terminated", bool(self.terminated))

    def __len__(self) -> int:
        return len(self.acts)

    @property
    def ret(self) -> float:
        """Undiscounted return (sum of rewards)."""
        return float(np.sum(self.rews, dtype=np.float64))

    def replace(self, **changes: Any) -> Trajectory:
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True, eq=False)
class Modification(BitExactRecord):
    """Ground truth of what an adversary changed in one trajectory. Never shown to the learner.

    Each entry of the per-step arrays describes one altered step ``steps[k]``.
    """

    traj_id: int
    """Id of the modified trajectory (the same id as the clean original)."""
    attack: str
    """Name of the modification strategy, e.g. ``reward-gradient``."""
    steps: np.ndarray
    """int64 (K,): indices of the altered steps, distinct."""
    src_steps: np.ndarray
    """int64 (K,): index of the state copied into ``steps[k]``, or -1 when no state was copied."""
    old_acts: np.ndarray
    """int64 (K,): the action at ``steps[k]`` before the change."""
    new_acts: np.ndarray
    """int64 (K,): the action at ``steps[k]`` after the change (equal to old when unchanged)."""
    sigma: float
    """Adversarial strength sigma_adv of the batch this trajectory was modified in."""
    n_flips: int
    """Number of flip iterations asked for (``len(steps)`` may be smaller on short episodes)."""
    cost: float
    """Modification cost: see ``components.attacks`` for its definition."""

    def __post_init__(self) -> None:
        k = None
        for name in ("steps", "src_steps", "old_acts", "new_acts"):
            arr = _frozen_array(self, name, getattr(self, name), np.int64, 1)
            if k is None:
                k = len(arr)
            elif len(arr) != k:
                raise ValueError(f"{name} must have length {k}, got {len(arr)}")
        if len(np.unique(self.steps)) != len(self.steps):
            raise ValueError("steps must be distinct: a step is never modified twice")
        if not (0.0 <= float(self.sigma) <= 1.0):
            raise ValueError(f"sigma must be in [0, 1], got {self.sigma!r}")
        if int(self.n_flips) < 0:
            raise ValueError(f"n_flips must be >= 0, got {self.n_flips!r}")
        if not math.isfinite(float(self.cost)) or float(self.cost) < 0:
            raise ValueError(f"cost must be finite and >= 0, got {self.cost!r}")
        object.__setattr__(self, "traj_id", int(self.traj_id))
        object.__setattr__(self, "sigma", float(self.sigma))
        object.__setattr__(self, "n_flips", int(self.n_flips))
        object.__setattr__(self, "cost", float(self.cost))

    @property
    def n_steps(self) -> int:
        return len(self.steps)

    def steps_in(self, start: int, stop: int) -> np.ndarray:
        """int64: the altered steps in ``[start, stop)``, sorted."""
        steps = np.sort(self.steps)
        return steps[(steps >= start) & (steps < stop)]


class Verdict(enum.StrEnum):
    """The learner's decision on one partition (Algorithm 1)."""

    ACCEPT_HI = "accept_hi"
    """Both distances under their thresholds: weight beta_hi."""
    ACCEPT_MID = "accept_mid"
    """Exactly one distance under its threshold: weight beta_mid."""
    REJECT = "reject"
    """Neither under its threshold: discarded."""


@dataclasses.dataclass(frozen=True, eq=False)
class PartitionDecision(BitExactRecord):
    """The learner's accept/reject decision on one partition of one demonstration."""

    round: int
    """Round of the game (0 outside a game)."""
    traj_id: int
    """Id of the demonstration."""
    partition: int
    """Partition index i in [0, N)."""
    start: int
    """First step of the partition in the demonstration."""
    stop: int
    """One past the last step of the partition."""
    occupancy: float
    """Occupancy-measure distance o to the matching clean partitions."""
    frechet: float
    """Average discrete Fréchet distance f to the matching clean partitions."""
    o_thr: float
    """Occupancy threshold o_Thr used."""
    f_thr: float
    """Fréchet threshold f_Thr used."""
    verdict: Verdict
    """accept_hi, accept_mid or reject."""
    beta: float
    """Sample weight given to the partition (0 when rejected)."""
    match: str = ""
    """Match id in a tournament ('' outside one)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))
        for name in ("round", "traj_id", "partition", "start", "stop"):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in ("occupancy", "frechet", "o_thr", "f_thr", "beta"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if not (0 <= self.start < self.stop):
            raise ValueError(f"need 0 <= start < stop, got {self.start}, {self.stop}")

    @property
    def accepted(self) -> bool:
        return self.verdict is not Verdict.REJECT


def bootstrap_ci(values: Any, *, n_boot: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95% bootstrap confidence interval of the mean of ``values`` (percentile method,
    ``n_boot`` resamples drawn from ``seed``); nan for no values."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(v), size=(n_boot, len(v)))
    lo, hi = np.percentile(v[idx].mean(axis=1), [2.5, 97.5])
    return float(lo), float(hi)


@dataclasses.dataclass(frozen=True, eq=False)
class EvalStats(BitExactRecord):
    """Returns of K seeded evaluation episodes and their Table-1 statistics."""

    returns: np.ndarray
    """float64 (K,): undiscounted return of each episode."""
    seeds: np.ndarray
    """int64 (K,): reset seed of each episode."""
    lengths: np.ndarray
    """int64 (K,): number of steps of each episode."""
    mean: float
    std: float
    median: float
    max: float
    min: float
    ci95: tuple[float, float]
    """95% bootstrap confidence interval of the mean (percentile method)."""

    def __post_init__(self) -> None:
        r = _frozen_array(self, "returns", self.returns, np.float64, 1)
        s = _frozen_array(self, "seeds", self.seeds, np.int64, 1)
        ln = _frozen_array(self, "lengths", self.lengths, np.int64, 1)
        if not (len(r) == len(s) == len(ln)) or len(r) == 0:
            raise ValueError(
                f"returns, seeds and lengths must have one equal, non-zero length, got "
                f"{len(r)}, {len(s)}, {len(ln)}"
            )
        for name in ("mean", "std", "median", "max", "min"):
            object.__setattr__(self, name, float(getattr(self, name)))
        lo, hi = self.ci95
        object.__setattr__(self, "ci95", (float(lo), float(hi)))

    @property
    def episodes(self) -> int:
        return len(self.returns)

    @classmethod
    def from_returns(
        cls,
        returns: Any,
        seeds: Any,
        lengths: Any,
        *,
        n_boot: int = 2000,
        boot_seed: int = 0,
    ) -> EvalStats:
        """Statistics as in the paper's Table 1 (population std) plus a bootstrap CI."""
        r = np.asarray(returns, dtype=np.float64)
        if r.size == 0:
            raise ValueError("need at least one episode")
        lo, hi = bootstrap_ci(r, n_boot=n_boot, seed=boot_seed)
        return cls(
            returns=r,
            seeds=seeds,
            lengths=lengths,
            mean=float(r.mean()),
            std=float(r.std()),
            median=float(np.median(r)),
            max=float(r.max()),
            min=float(r.min()),
            ci95=(float(lo), float(hi)),
        )

    def summary(self) -> dict[str, Any]:
        return {
            "mean": self.mean,
            "std": self.std,
            "median": self.median,
            "max": self.max,
            "min": self.min,
            "ci95": list(self.ci95),
            "episodes": self.episodes,
        }


@dataclasses.dataclass(frozen=True, eq=False)
class RoundOutcome(BitExactRecord):
    """What the referee declares at the end of one round of the game."""

    match: str
    round: int
    sigma: float
    """sigma_adv the expert played."""
    o_thr: float
    f_thr: float
    n_demos: int
    n_modified: int
    """How many demonstrations the expert modified (ground truth)."""
    n_modified_accepted: int
    """How many modified demonstrations the learner accepted (see the game's definition)."""
    winner: str
    """``expert`` or ``learner``."""
    mean_reward: float
    """Mean evaluation return of the learner's policy after this round."""
    demo_thr: float = math.inf
    """Demonstration-level threshold used (inf: no demonstration-level check)."""
    attack: str = ""
    """Modification strategy the expert played this round ('' : the run's only attack)."""
    kept_earlier: int = 0
    """Partitions of earlier rounds' demonstrations still accepted with the same weight
    (a ``redecide`` learner; 0 otherwise)."""
    dropped_earlier: int = 0
    """Partitions accepted in the previous round that this round rejects or reweighs."""
    trusted_agreement: float = math.nan
    """Share of T_C's steps on which the learner's policy after this round takes T_C's
    action (the learner's own check, no ground truth in it; nan: not measured)."""
    trusted_base: float = math.nan
    """The same share for the policy of T_C alone (the match's start)."""

    def __post_init__(self) -> None:
        if self.winner not in ("expert", "learner"):
            raise ValueError(f"winner must be 'expert' or 'learner', got {self.winner!r}")
        for name in (
            "round",
            "n_demos",
            "n_modified",
            "n_modified_accepted",
            "kept_earlier",
            "dropped_earlier",
        ):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in (
            "sigma",
            "o_thr",
            "f_thr",
            "mean_reward",
            "demo_thr",
            "trusted_agreement",
            "trusted_base",
        ):
            object.__setattr__(self, name, float(getattr(self, name)))


MATCH_EVENTS = ("start", "end")
"""The events of a match on the ``/matches`` topic."""


@dataclasses.dataclass(frozen=True, eq=False)
class EvalEpisode(BitExactRecord):
    """One evaluation episode of a learner's policy, with the lander's x/y path."""

    match: str
    round: int
    learner: str
    """Name of the learner (strategy) that was evaluated."""
    seed: int
    """Reset seed of the episode."""
    ret: float
    """Undiscounted return."""
    length: int
    """Number of steps."""
    x: np.ndarray
    """float32 (P,): lander x position at each recorded point (usually P = length + 1)."""
    y: np.ndarray
    """float32 (P,): lander y position, same length as ``x``."""

    def __post_init__(self) -> None:
        x = _frozen_array(self, "x", self.x, np.float32, 1)
        y = _frozen_array(self, "y", self.y, np.float32, 1)
        if len(x) != len(y):
            raise ValueError(f"x and y must have equal length, got {len(x)} and {len(y)}")
        for name in ("round", "seed", "length"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "ret", float(self.ret))
        object.__setattr__(self, "match", str(self.match))
        object.__setattr__(self, "learner", str(self.learner))


@dataclasses.dataclass(frozen=True, eq=False)
class MatchEvent(BitExactRecord):
    """Start or end of one match of a tournament (or of one point of a sweep)."""

    match: str
    event: str
    """``start`` or ``end``."""
    expert: str
    """Expert (adversary) strategy."""
    learner: str
    """Learner (defence) strategy."""
    seed: int
    status: str = ""
    """``complete`` on the end event of a match that played every round; '' on its start."""
    detail: str = ""
    """Free text ('' in the harness's recordings)."""

    def __post_init__(self) -> None:
        if self.event not in MATCH_EVENTS:
            raise ValueError(f"event must be one of {MATCH_EVENTS}, got {self.event!r}")
        object.__setattr__(self, "seed", int(self.seed))
        for name in ("match", "expert", "learner", "status", "detail"):
            object.__setattr__(self, name, str(getattr(self, name)))
