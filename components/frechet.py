"""The learner's discrete Fréchet distance (paper, section 3.1): compiled kernels, threads.

The learner compares each partition tau_{d,i} of a demonstration with the matching clean
partitions T_{C,i}; this module computes the Fréchet side of that comparison
(:mod:`components.occupancy` the occupancy side).

Between curves ``a`` (n, d) and ``b`` (m, d), with the Euclidean ground metric
``c(i, j) = ||a_i - b_j||``, the discrete Fréchet distance (Eiter and Mannila, 1994) is
``F(a, b) = ca(n-1, m-1)`` where ``ca(0, 0) = c(0, 0)`` and otherwise
``ca(i, j) = max(c(i, j), min(ca(i-1, j), ca(i-1, j-1), ca(i, j-1)))`` (terms with a negative
index are absent). It is the smallest, over monotone couplings of the two point sequences,
of the largest distance between coupled points. ``F(a, a) = 0`` and ``F(a, b) = F(b, a)``.

Because ``sqrt`` is monotone it commutes with ``max`` and ``min``, so every kernel here runs
the recurrence on *squared* distances and takes one ``sqrt`` per pair at the end: the result
is exact, not an approximation. Arithmetic is float64 throughout; the only differences from
the plain full-table reference :func:`frechet_reference` are the order of the d-term sums
(and fused multiply-adds), i.e. a few units in the last place.

* :func:`frechet` one pair, rolling row: O(min(n, m)) memory.
* :func:`pairwise_frechet` the (K, M) matrix ``F(query_k, ref_j)`` for K query curves and
  M reference curves, in parallel over cores;
* :func:`average_frechet` the learner's hot loop: its row means, the average Fréchet
  distance of each query (a demonstration partition) to the references (the clean
  partitions T_{C,i}).

The batched kernels take curves of any lengths, packed into one flat float64 array plus
offsets (:func:`pack`). Internally the references are sorted by length and grouped
``LANES`` at a time; a group is laid out dimension-major and lane-minor so that one pass
over a query point updates the DP rows of all ``LANES`` references of the group with SIMD
instructions (the squared distance and the recurrence are fused in one loop). Shorter
references of a group are zero-padded: padding cells lie to the right of a reference's
last column, and the recurrence never looks right, so they do not change its result.
Dimensions are zero-padded to a multiple of 4 (an exact no-op for the distances); the
last 8 (or 4) are fused with the recurrence, earlier ones are summed in a first pass.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from typing import Any

import numba
import numba.core.config as numba_config
import numpy as np
from numba import njit

from components.frechet_batched import FASTMATH, LANES, build_groups, pairwise_kernel

if "NUMBA_THREADING_LAYER" not in os.environ:
    # numba's default OpenMP layer leaves its worker threads spinning after a parallel
    # kernel, and torch's training right after it (the learner scores, then trains) ran
    # up to 17x slower on 2 cores (1.2 s -> 20.8 s for one policy fit, measured side by
    # side); the built-in workqueue layer does not spin and runs the kernels as fast.
    numba_config.THREADING_LAYER = "workqueue"  # pyright: ignore[reportAttributeAccessIssue]

__all__ = [
    "LANES",
    "average_frechet",
    "average_frechet_packed",
    "frechet",
    "frechet_reference",
    "get_threads",
    "pack",
    "pairwise_frechet",
    "pairwise_frechet_packed",
    "set_threads",
    "warmup",
]


# --------------------------------------------------------------------------------------
# Threads
# --------------------------------------------------------------------------------------


def get_threads() -> int:
    """Number of threads the parallel kernels use (numba's setting for this thread)."""
    return int(numba.get_num_threads())


def set_threads(n: int) -> int:
    """Set the number of threads of the parallel kernels; return the previous setting.

    ``n`` must be in ``[1, numba.config.NUMBA_NUM_THREADS]``. Like numba's own setting it
    applies to parallel calls made from the calling Python thread.
    """
    n = int(n)
    # numba's config module sets its attributes from the environment at import
    limit = int(numba_config.NUMBA_NUM_THREADS)  # pyright: ignore[reportAttributeAccessIssue]
    if not 1 <= n <= limit:
        raise ValueError(f"threads must be in [1, {limit}], got {n}")
    prev = get_threads()
    numba.set_num_threads(n)
    return prev


@contextlib.contextmanager
def _threads(n: int | None) -> Iterator[None]:
    if n is None:
        yield
        return
    prev = set_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(prev)


# --------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------


def _as_curve(x: Any, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape (n, d), got shape {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(
            f"{name} needs at least one point of at least one dimension, got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has non-finite values")
    return arr


def _check_packed(flat: Any, off: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    flat = np.ascontiguousarray(flat, dtype=np.float64)
    off = np.ascontiguousarray(off, dtype=np.int64)
    if flat.ndim != 2 or flat.shape[1] < 1:
        raise ValueError(f"{name}: flat array must have shape (total, d), got {flat.shape}")
    if off.ndim != 1 or len(off) < 1 or off[0] != 0 or off[-1] != len(flat):
        raise ValueError(f"{name}: offsets must be 1-D, start at 0 and end at {len(flat)}")
    if len(off) > 1 and np.any(np.diff(off) < 1):
        raise ValueError(f"{name}: every curve needs at least one point")
    if not np.isfinite(flat).all():
        raise ValueError(f"{name} has non-finite values")
    return flat, off


def pack(curves: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Pack curves of shapes (n_k, d) into ``flat`` float64 (sum n_k, d) and ``offsets``.

    ``offsets`` is int64 (K + 1,): curve k is ``flat[offsets[k]:offsets[k + 1]]``. All curves
    need the same d >= 1 and at least one point; values must be finite.
    """
    arrs = [_as_curve(c, f"curve {k}") for k, c in enumerate(curves)]
    if not arrs:
        raise ValueError("need at least one curve")
    d = arrs[0].shape[1]
    for k, a in enumerate(arrs):
        if a.shape[1] != d:
            raise ValueError(f"curve {k} has dimension {a.shape[1]}, expected {d}")
    off = np.zeros(len(arrs) + 1, dtype=np.int64)
    np.cumsum([len(a) for a in arrs], out=off[1:])
    return np.ascontiguousarray(np.concatenate(arrs, axis=0)), off


# --------------------------------------------------------------------------------------
# One pair
# --------------------------------------------------------------------------------------


def frechet_reference(a: Any, b: Any) -> float:
    """Discrete Fréchet distance by the textbook full-table DP (O(nm) memory), for tests."""
    a = _as_curve(a, "a")
    b = _as_curve(b, "b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"dimension mismatch: {a.shape[1]} and {b.shape[1]}")
    c = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))
    n, m = c.shape
    ca = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            if i == 0 and j == 0:
                prev = 0.0
            elif i == 0:
                prev = ca[0, j - 1]
            elif j == 0:
                prev = ca[i - 1, 0]
            else:
                prev = min(ca[i - 1, j], ca[i - 1, j - 1], ca[i, j - 1])
            ca[i, j] = max(c[i, j], prev)
    return float(ca[n - 1, m - 1])


@njit(cache=True, fastmath=FASTMATH, boundscheck=False, inline="always")
def _sqdist(a: np.ndarray, i: int, b: np.ndarray, j: int) -> float:
    s = 0.0
    for k in range(a.shape[1]):
        t = a[i, k] - b[j, k]
        s += t * t
    return s


@njit(cache=True, fastmath=FASTMATH, boundscheck=False)
def _frechet_sq_rows(a: np.ndarray, b: np.ndarray) -> float:
    """Squared Fréchet distance, one rolling row of len(b) (the caller makes b the shorter)."""
    n = a.shape[0]
    m = b.shape[0]
    row = np.empty(m)
    left = 0.0
    for j in range(m):
        x = _sqdist(a, 0, b, j)
        left = x if x > left else left
        row[j] = left
    for i in range(1, n):
        diag = row[0]
        x = _sqdist(a, i, b, 0)
        left = x if x > diag else diag
        row[0] = left
        for j in range(1, m):
            up = row[j]
            t = diag if diag < up else up
            t = t if t < left else left
            x = _sqdist(a, i, b, j)
            left = x if x > t else t
            row[j] = left
            diag = up
    return float(row[m - 1])


def frechet(a: Any, b: Any) -> float:
    """Discrete Fréchet distance between curves (n, d) and (m, d), Euclidean ground metric.

    Any n, m >= 1 and d >= 1; inputs are converted to float64. Compiled (numba), rolling
    row of min(n, m) values. For many pairs use :func:`average_frechet` or
    :func:`pairwise_frechet`, which are much faster per pair.
    """
    a = _as_curve(a, "a")
    b = _as_curve(b, "b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"dimension mismatch: {a.shape[1]} and {b.shape[1]}")
    if a.shape[0] >= b.shape[0]:
        return float(np.sqrt(_frechet_sq_rows(a, b)))
    return float(np.sqrt(_frechet_sq_rows(b, a)))


def _prepare(qflat: Any, qoff: Any, rflat: Any, roff: Any) -> tuple[Any, ...]:
    qflat, qoff = _check_packed(qflat, qoff, "queries")
    rflat, roff = _check_packed(rflat, roff, "refs")
    if len(roff) < 2:
        raise ValueError("need at least one reference curve")
    d = qflat.shape[1]
    if rflat.shape[1] != d:
        raise ValueError(f"dimension mismatch: queries {d}, refs {rflat.shape[1]}")
    D = 4 * ((d + 3) // 4)  # zero dimensions change no distance
    if D != d:
        q = np.zeros((len(qflat), D))
        q[:, :d] = qflat
    else:
        q = qflat
    order = np.argsort(np.diff(roff), kind="stable").astype(np.int64)
    R, goff, glen, lane_len, lane_ref = build_groups(rflat, roff, order, D)
    return q, qoff, R, goff, glen, lane_len, lane_ref, len(roff) - 1


def average_frechet_packed(
    qflat: Any, qoff: Any, rflat: Any, roff: Any, *, threads: int | None = None
) -> np.ndarray:
    """:func:`average_frechet` on packed inputs (see :func:`pack`): float64 (K,)."""
    return pairwise_frechet_packed(qflat, qoff, rflat, roff, threads=threads).mean(axis=1)


def average_frechet(
    queries: Sequence[Any], refs: Sequence[Any], *, threads: int | None = None
) -> np.ndarray:
    """Mean discrete Fréchet distance of each query curve to a set of reference curves.

    ``queries``: K curves (n_k, d); ``refs``: M >= 1 curves (m_j, d); lengths may differ.
    Returns float64 (K,) with entry k = ``mean_j frechet(queries[k], refs[j])``, exact to
    float64 rounding: the row means of :func:`pairwise_frechet`. Parallel over (query,
    group of ``LANES`` references) with ``numba.prange``; ``threads`` overrides the thread
    count for this call. The result does not depend on the thread count.
    """
    if len(queries) == 0:
        return np.zeros(0)
    return average_frechet_packed(*pack(queries), *pack(refs), threads=threads)


def pairwise_frechet_packed(
    qflat: Any, qoff: Any, rflat: Any, roff: Any, *, threads: int | None = None
) -> np.ndarray:
    """:func:`pairwise_frechet` on packed inputs (see :func:`pack`): float64 (K, M)."""
    q, qoff, R, goff, glen, lane_len, lane_ref, M = _prepare(qflat, qoff, rflat, roff)
    if len(qoff) < 2:
        return np.zeros((0, M))
    with _threads(threads):
        return pairwise_kernel(q, qoff, R, goff, glen, lane_len, lane_ref, M)


def pairwise_frechet(
    queries: Sequence[Any], refs: Sequence[Any], *, threads: int | None = None
) -> np.ndarray:
    """Discrete Fréchet distances between every query and every reference: float64 (K, M).

    Same kernel, arguments and guarantees as :func:`average_frechet`; entry [k, j] is
    ``frechet(queries[k], refs[j])`` up to float64 rounding.
    """
    if len(queries) == 0:
        return np.zeros((0, len(refs)))
    return pairwise_frechet_packed(*pack(queries), *pack(refs), threads=threads)


def warmup() -> None:
    """Compile (or load from numba's cache) every Fréchet kernel, for both code paths."""
    rng = np.random.default_rng(0)
    for d in (8, 9):
        a = rng.standard_normal((3, d))
        b = rng.standard_normal((2, d))
        frechet(a, b)
        pairwise_frechet([a], [b, a])
        average_frechet([a], [b, a])
