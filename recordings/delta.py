"""Trajectories recorded once: a copy written as a reference to the first, a demonstration
as a reference to its clean original plus the rows that differ (format version 2).

A tournament's matches of one seed share that seed's clean pool, and a demonstration is a
pool trajectory with at most a few of its steps changed. The writer keeps a
:class:`CleanIndex` of the clean trajectories it has written. A trajectory identical to one
already written is recorded as a reference to it, with no rows. A demonstration whose match
holds its clean original (same id, same length) is recorded as a reference to that original
plus the observation rows, actions and rewards that differ bit for bit, whenever that is
smaller than the whole demonstration. Resolving a reference (:func:`resolve`) gives back the
trajectory bit for bit.

What is compared and stored is exactly what the trajectory holds: no tolerance, no
rounding, so a reference loses nothing.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from components.types import Trajectory

__all__ = ["CleanIndex", "Delta", "TrajectoryRef", "delta_of", "resolve"]

_OBS_ROW_COST = 2  # bytes of a row index (packed varint), besides the row's floats


@dataclasses.dataclass(frozen=True)
class Delta:
    """What replaces rows of the referenced trajectory: observation rows ``obs_rows`` by
    ``obs`` (float32, one row each), actions at ``act_steps`` by ``acts``, rewards at
    ``rew_steps`` by ``rews``. Empty arrays: an exact copy."""

    obs_rows: np.ndarray
    obs: np.ndarray
    act_steps: np.ndarray
    acts: np.ndarray
    rew_steps: np.ndarray
    rews: np.ndarray

    @classmethod
    def empty(cls, obs_dim: int) -> Delta:
        none = np.zeros(0, np.int64)
        return cls(
            none, np.zeros((0, obs_dim), np.float32), none, none, none, np.zeros(0, np.float32)
        )

    @property
    def n_rows(self) -> int:
        return len(self.obs_rows) + len(self.act_steps) + len(self.rew_steps)


@dataclasses.dataclass(frozen=True)
class TrajectoryRef:
    """A decoded reference (what :func:`recordings.codec.decode` gives for one): trajectory
    ``id`` of match ``ref_match`` on ``/pool/clean`` with ``delta`` applied, and the fields the
    message carries itself. A :class:`~recordings.reader.Recording` resolves it before
    handing it out."""

    ref_match: str
    id: int
    seed: int
    source: str
    terminated: bool
    n_steps: int
    delta: Delta


def _bits(arr: np.ndarray) -> np.ndarray:
    """The raw 32-bit patterns of a float32 array (NaNs and signed zeros compared exactly)."""
    return np.ascontiguousarray(arr, np.float32).view(np.uint32)


def delta_of(base: Trajectory, traj: Trajectory) -> Delta | None:
    """The rows by which ``traj`` differs from ``base``; None when the two differ in shape or
    the rows would take as many bytes as ``traj`` itself."""
    if traj.obs.shape != base.obs.shape:
        return None
    obs_rows = np.flatnonzero((_bits(traj.obs) != _bits(base.obs)).any(axis=1))
    act_steps = np.flatnonzero(traj.acts != base.acts)
    rew_steps = np.flatnonzero(_bits(traj.rews) != _bits(base.rews))
    width = traj.obs.shape[1]
    cost = len(obs_rows) * (4 * width + _OBS_ROW_COST) + 3 * len(act_steps) + 6 * len(rew_steps)
    if cost >= traj.obs.size * 4 + 5 * len(traj.acts):
        return None
    return Delta(
        obs_rows=obs_rows.astype(np.int64),
        obs=np.ascontiguousarray(traj.obs[obs_rows], np.float32),
        act_steps=act_steps.astype(np.int64),
        acts=traj.acts[act_steps].astype(np.int64),
        rew_steps=rew_steps.astype(np.int64),
        rews=np.ascontiguousarray(traj.rews[rew_steps], np.float32),
    )


def _check(steps: np.ndarray, values: np.ndarray, limit: int, what: str) -> None:
    if len(steps) != len(values):
        raise ValueError(f"{len(steps)} {what} indices but {len(values)} values")
    if len(steps) and (steps.min() < 0 or steps.max() >= limit or np.any(np.diff(steps) <= 0)):
        raise ValueError(f"{what} indices must be increasing and in [0, {limit})")


def resolve(base: Trajectory, ref: TrajectoryRef) -> Trajectory:
    """The trajectory ``ref`` stands for, given the trajectory it references.

    Raises ValueError when the reference does not fit ``base`` (another length, rows out of
    range or not increasing)."""
    if ref.n_steps != len(base.acts):
        raise ValueError(
            f"references a trajectory of {len(base.acts)} steps but has {ref.n_steps} steps"
        )
    d = ref.delta
    same_fields = (ref.id, ref.seed, ref.source, ref.terminated) == (
        base.id, base.seed, base.source, base.terminated,
    )  # fmt: skip
    values = d.obs.size + d.acts.size + d.rews.size
    if d.n_rows == 0 and values == 0 and same_fields:
        return base  # an exact copy: the record itself (records are immutable)
    width = base.obs.shape[1]
    if d.obs.size % width:
        raise ValueError(f"{d.obs.size} observation values are not whole rows of {width}")
    rows = d.obs.reshape(-1, width)
    _check(d.obs_rows, rows, len(base.obs), "observation row")
    _check(d.act_steps, d.acts, len(base.acts), "action step")
    _check(d.rew_steps, d.rews, len(base.rews), "reward step")
    obs, acts, rews = base.obs.copy(), base.acts.copy(), base.rews.copy()
    obs[d.obs_rows] = rows
    acts[d.act_steps] = d.acts
    rews[d.rew_steps] = d.rews
    return Trajectory(
        obs=obs,
        acts=acts,
        rews=rews,
        id=ref.id,
        seed=ref.seed,
        source=ref.source,
        terminated=ref.terminated,
    )


def _digest(role: str, traj: Trajectory) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    h.update(f"{role}\0{traj.id}\0{traj.seed}\0{traj.source}\0{traj.terminated}\0".encode())
    for arr in (_bits(traj.obs), traj.acts, _bits(traj.rews)):
        h.update(np.ascontiguousarray(arr).tobytes())
        h.update(b"\0")
    return h.digest()


def same(a: Trajectory, b: Trajectory) -> bool:
    """Bit-for-bit equality of two trajectories (every field)."""
    return (
        a.id == b.id
        and a.seed == b.seed
        and a.source == b.source
        and a.terminated == b.terminated
        and a.obs.shape == b.obs.shape
        and np.array_equal(_bits(a.obs), _bits(b.obs))
        and np.array_equal(a.acts, b.acts)
        and np.array_equal(_bits(a.rews), _bits(b.rews))
    )


class CleanIndex:
    """The clean trajectories (``/pool/clean``) a writer has recorded, by (match, id): the
    first one recorded under each key, which is what a reference to that key means."""

    def __init__(self) -> None:
        self._first: dict[tuple[str, int], Trajectory] = {}
        self._owners: dict[bytes, list[str]] = {}

    def get(self, match: str, traj_id: int) -> Trajectory | None:
        return self._first.get((match, int(traj_id)))

    def find(self, role: str, traj: Trajectory) -> tuple[bytes, str | None]:
        """``traj``'s digest and the match of an identical trajectory (same role) recorded
        before, which a reference may point to (None: it must be written whole)."""
        digest = _digest(role, traj)
        for candidate in self._owners.get(digest, ()):
            first = self._first.get((candidate, traj.id))
            if first is not None and same(first, traj):
                return digest, candidate
        return digest, None

    def add(self, match: str, traj: Trajectory, digest: bytes, owner: str | None) -> None:
        """Record that ``traj`` (of ``digest``, a copy of ``owner``'s) was written under
        ``match``."""
        key = (match, traj.id)
        if key not in self._first:  # a reference to a key means its first trajectory
            # one object per distinct trajectory, however many matches record it
            self._first[key] = self._first[(owner, traj.id)] if owner is not None else traj
            self._owners.setdefault(digest, []).append(match)

    def remember(self, match: str, role: str, traj: Trajectory) -> str | None:
        """:meth:`find` then :meth:`add`: the match a reference to ``traj`` may point to."""
        digest, owner = self.find(role, traj)
        self.add(match, traj, digest, owner)
        return owner
