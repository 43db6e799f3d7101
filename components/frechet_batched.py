"""The batched SIMD kernels behind :func:`components.frechet.pairwise_frechet` and
:func:`~components.frechet.average_frechet`: references grouped ``LANES`` at a time, laid
out dimension-major and lane-minor, and the fused squared-distance recurrence over a
group's lanes (the layout is described below). :mod:`components.frechet` checks and packs
the inputs and holds the public functions.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["FASTMATH", "LANES", "build_groups", "pairwise_kernel"]

LANES = 16
"""References processed together by one SIMD pass of the batched Fréchet kernels."""

FASTMATH = {"contract"}
"""Only allow fused multiply-add: no reassociation, no NaN/inf assumptions."""


# --------------------------------------------------------------------------------------
# Batched kernels
# --------------------------------------------------------------------------------------
#
# A group holds LANES references, padded to the group's longest length L, as a (D, E)
# float64 block with E = L * LANES and element [k, j * LANES + l] = coordinate k of point j
# of lane l. A DP row is a buffer of LANES + E values: buf[LANES + j * LANES + l] is
# ca(i, j) squared for lane l, and buf[0:LANES] is a guard column j = -1. The left
# neighbour of element f is f - LANES, so the recurrence has dependence distance LANES and
# LLVM vectorises the fused loop over f.
#
# The guard column makes column 0 an ordinary element of the loop: for rows i >= 1 the
# guards of both rows hold +inf, so min(ca(i-1, -1), ca(i-1, 0), ca(i, -1)) = ca(i-1, 0);
# row 0 is computed from a virtual row -1 that is +inf everywhere except its guard, 0, so
# that ca(0, 0) = max(c(0, 0), 0) and ca(0, j) = max(c(0, j), ca(0, j - 1)). Every row is
# then one loop over exactly E elements, a multiple of LANES that the loop bound states
# explicitly (``(E // LANES) * LANES``): LLVM then needs no scalar remainder loop, which
# would keep the query coordinates alive in scalar registers across the vector loop and
# force it to spill some of their broadcast copies to the stack (one extra load per
# spilled coordinate and vector of cells). No array is sliced inside the loops (slices
# cost atomic reference counting) and all indices are provably non-negative (no
# wrap-around code), which is what lets the loops vectorise.
#
# Only the order of the d-term sums is fixed by the code below (``_sq8`` / ``_sq4``); the
# recurrence uses min / max only, which are exact, so the guard layout changes no result.


@njit(cache=True, fastmath=FASTMATH, boundscheck=False)
def _sq8(R, k, f, p0, p1, p2, p3, p4, p5, p6, p7):
    # Two partial sums: shorter dependency chains than one sequential sum.
    t = p0 - R[k, f]
    s = t * t
    u = p4 - R[k + 4, f]
    v = u * u
    t = p1 - R[k + 1, f]
    s += t * t
    u = p5 - R[k + 5, f]
    v += u * u
    t = p2 - R[k + 2, f]
    s += t * t
    u = p6 - R[k + 6, f]
    v += u * u
    t = p3 - R[k + 3, f]
    s += t * t
    u = p7 - R[k + 7, f]
    v += u * u
    return s + v


@njit(cache=True, fastmath=FASTMATH, boundscheck=False)
def _sq4(R, k, f, p0, p1, p2, p3):
    t = p0 - R[k, f]
    s = t * t
    u = p2 - R[k + 2, f]
    v = u * u
    t = p1 - R[k + 1, f]
    s += t * t
    u = p3 - R[k + 3, f]
    v += u * u
    return s + v


@njit(cache=True, fastmath=FASTMATH, boundscheck=False)
def _acc_dims(q, i, R, acc):
    """acc[f] = squared distance over the dimensions before the fused tail chunk."""
    E = R.shape[1]
    D = R.shape[0]
    stop = D - 8 if D % 8 == 0 else D - 4
    for k in range(0, stop, 8):
        p0 = q[i, k]
        p1 = q[i, k + 1]
        p2 = q[i, k + 2]
        p3 = q[i, k + 3]
        p4 = q[i, k + 4]
        p5 = q[i, k + 5]
        p6 = q[i, k + 6]
        p7 = q[i, k + 7]
        if k == 0:
            for f in range(E):
                acc[f] = _sq8(R, 0, f, p0, p1, p2, p3, p4, p5, p6, p7)
        else:
            for f in range(E):
                acc[f] += _sq8(R, k, f, p0, p1, p2, p3, p4, p5, p6, p7)


@njit(cache=True, fastmath=FASTMATH, boundscheck=False, inline="always")
def _row(q, i, R, acc, prev, cur):
    """DP row of query point i from the row before (prev) into cur, both with guards.

    The squared distance and the recurrence are fused. The four loops differ only in the
    distance term (8- or 4-wide tail chunk, with or without the accumulated leading
    dimensions); they are spelt out so that each one is a straight vectorisable loop.
    Inlined into the row loop of :func:`_group_sq` (a few per cent: less per-row set-up).
    """
    E = R.shape[1]
    D = R.shape[0]
    w = 8 if D % 8 == 0 else 4
    k = D - w
    p0 = q[i, k]
    p1 = q[i, k + 1]
    p2 = q[i, k + 2]
    p3 = q[i, k + 3]
    p4 = q[i, k + 4] if w == 8 else 0.0
    p5 = q[i, k + 5] if w == 8 else 0.0
    p6 = q[i, k + 6] if w == 8 else 0.0
    p7 = q[i, k + 7] if w == 8 else 0.0
    n = (E // LANES) * LANES  # == E; the explicit multiple removes the remainder loop
    if acc is None:
        if w == 8:
            for f in range(n):
                x = _sq8(R, k, f, p0, p1, p2, p3, p4, p5, p6, p7)
                up = prev[f + LANES]
                dg = prev[f]
                lf = cur[f]
                t = dg if dg < up else up
                t = t if t < lf else lf
                cur[f + LANES] = x if x > t else t
        else:
            for f in range(n):
                x = _sq4(R, k, f, p0, p1, p2, p3)
                up = prev[f + LANES]
                dg = prev[f]
                lf = cur[f]
                t = dg if dg < up else up
                t = t if t < lf else lf
                cur[f + LANES] = x if x > t else t
    else:
        if w == 8:
            for f in range(n):
                x = acc[f] + _sq8(R, k, f, p0, p1, p2, p3, p4, p5, p6, p7)
                up = prev[f + LANES]
                dg = prev[f]
                lf = cur[f]
                t = dg if dg < up else up
                t = t if t < lf else lf
                cur[f + LANES] = x if x > t else t
        else:
            for f in range(n):
                x = acc[f] + _sq4(R, k, f, p0, p1, p2, p3)
                up = prev[f + LANES]
                dg = prev[f]
                lf = cur[f]
                t = dg if dg < up else up
                t = t if t < lf else lf
                cur[f + LANES] = x if x > t else t


@njit(cache=True, fastmath=FASTMATH, boundscheck=False)
def _group_sq(q, q0, n, R, acc, b1, b2):
    """Last DP row (squared, with its guard) of query rows q[q0:q0+n] against one group."""
    E = R.shape[1]
    prev = b1[: E + LANES]
    cur = b2[: E + LANES]
    # The virtual row -1 (see above) in prev; cur's guard is +inf for every row.
    prev[:LANES] = 0.0
    prev[LANES:] = np.inf
    cur[:LANES] = np.inf
    for i in range(q0, q0 + n):
        if acc is not None:
            _acc_dims(q, i, R, acc)
        _row(q, i, R, acc, prev, cur)
        if i == q0:
            prev[:LANES] = np.inf  # the virtual row's buffer now serves real rows
        prev, cur = cur, prev
    return prev


@njit(cache=True, fastmath=FASTMATH, boundscheck=False)
def _task(q, qoff, kq, R, goff, glen, g, b1, b2, acc):
    D = q.shape[1]
    E = glen[g] * LANES
    Rg = R[goff[g] : goff[g + 1]].reshape((D, E))
    q0 = qoff[kq]
    n = qoff[kq + 1] - q0
    if D <= 8:
        return _group_sq(q, q0, n, Rg, None, b1, b2)
    return _group_sq(q, q0, n, Rg, acc[:E], b1, b2)


@njit(cache=True, parallel=True)
def pairwise_kernel(q, qoff, R, goff, glen, lane_len, lane_ref, M):
    K = qoff.shape[0] - 1
    G = glen.shape[0]
    emax = glen.max() * LANES
    out = np.empty((K, M))
    for t in prange(K * G):
        kq = t // G
        g = t - kq * G
        b1 = np.empty(LANES + emax)
        b2 = np.empty(LANES + emax)
        acc = np.empty(emax if q.shape[1] > 8 else 1)
        res = _task(q, qoff, kq, R, goff, glen, g, b1, b2, acc)
        for lane in range(LANES):
            ml = lane_len[g, lane]
            if ml > 0:
                out[kq, lane_ref[g, lane]] = np.sqrt(res[ml * LANES + lane])
    return out


@njit(cache=True)
def build_groups(flat, off, order, D):
    M = order.shape[0]
    d = flat.shape[1]
    G = (M + LANES - 1) // LANES
    glen = np.zeros(G, dtype=np.int64)
    goff = np.zeros(G + 1, dtype=np.int64)
    lane_len = np.zeros((G, LANES), dtype=np.int64)
    lane_ref = np.full((G, LANES), -1, dtype=np.int64)
    for g in range(G):
        L = 0
        for lane in range(LANES):
            t = g * LANES + lane
            if t < M:
                r = order[t]
                ln = off[r + 1] - off[r]
                lane_len[g, lane] = ln
                lane_ref[g, lane] = r
                L = max(L, ln)
        glen[g] = L
        goff[g + 1] = goff[g] + D * L * LANES
    R = np.zeros(goff[G])
    for g in range(G):
        E = glen[g] * LANES
        base = goff[g]
        for lane in range(LANES):
            r = lane_ref[g, lane]
            if r < 0:
                continue
            for j in range(lane_len[g, lane]):
                for k in range(d):
                    R[base + k * E + j * LANES + lane] = flat[off[r] + j, k]
    return R, goff, glen, lane_len, lane_ref
