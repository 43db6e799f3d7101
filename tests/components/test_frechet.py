"""The discrete Fréchet kernels (components.frechet)."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from components import frechet as dist

RTOL = 1e-9
ATOL = 1e-12


def curves(rng: np.random.Generator, k: int, d: int, lo: int = 1, hi: int = 12) -> list[np.ndarray]:
    return [rng.standard_normal((int(rng.integers(lo, hi + 1)), d)) for _ in range(k)]


def reference_matrix(qs, rs) -> np.ndarray:
    return np.array([[dist.frechet_reference(a, b) for b in rs] for a in qs])


# --------------------------------------------------------------------------------------
# One pair: known answers
# --------------------------------------------------------------------------------------

KNOWN = [
    # c = |a_i - b_j|: rows 0 2 / 1 1 / 2 0; best coupling (0,0)(1,0)(2,1) has max 1.
    ([[0.0], [1.0], [2.0]], [[0.0], [2.0]], 1.0),
    ([[0.0, 0.0]], [[3.0, 4.0]], 5.0),  # single points: their distance
    ([[0.0]], [[1.0], [-3.0], [2.0]], 3.0),  # a point against a curve: the farthest point
    ([[0.0], [1.0]], [[1.0], [0.0]], 1.0),  # reversed segment: the start pair forces 1
    # Fréchet is not Hausdorff: same point sets, order matters.
    ([[0.0], [2.0], [0.0], [2.0]], [[0.0], [0.0], [2.0], [2.0]], 2.0),
    # (a0,b0) (a1,b0) (a2,b1) (a3,b1): distances 0 1 1 0.
    ([[0.0], [1.0], [2.0], [3.0]], [[0.0], [3.0]], 1.0),
]


def _batched(a, b) -> float:
    return float(dist.pairwise_frechet([a], [b])[0, 0])


@pytest.mark.parametrize("a, b, expected", KNOWN)
@pytest.mark.parametrize(
    "fn", [dist.frechet, dist.frechet_reference, _batched], ids=["frechet", "reference", "batched"]
)
def test_known_small_cases(fn, a, b, expected):
    assert fn(a, b) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert fn(b, a) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_hand_computed_2d_case():
    # a = (0,0) (1,0) (2,0); b = (0,1) (2,1): every coupling pairs (1,0) with a b point at
    # distance sqrt(2); the ends are at distance 1.
    a = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    b = [[0.0, 1.0], [2.0, 1.0]]
    assert dist.frechet(a, b) == pytest.approx(np.sqrt(2.0), rel=1e-14)
    assert dist.pairwise_frechet([a], [b])[0, 0] == pytest.approx(np.sqrt(2.0), rel=1e-14)


@pytest.mark.parametrize("d", [1, 3, 8])
def test_translation_gives_norm_of_shift(rng, d):
    a = rng.standard_normal((20, d))
    v = rng.standard_normal(d)
    expected = float(np.linalg.norm(v))
    assert dist.frechet(a, a + v) == pytest.approx(expected, rel=1e-9)
    assert dist.pairwise_frechet([a], [a + v])[0, 0] == pytest.approx(expected, rel=1e-9)


# --------------------------------------------------------------------------------------
# One pair: against the reference
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("d", [1, 2, 8, 9, 12])
@pytest.mark.parametrize("n, m", [(1, 1), (1, 7), (7, 1), (5, 13), (13, 5), (50, 50)])
def test_frechet_matches_reference(rng, n, m, d):
    a = rng.standard_normal((n, d))
    b = rng.standard_normal((m, d)) * 0.5 + 0.3
    ref = dist.frechet_reference(a, b)
    assert dist.frechet(a, b) == pytest.approx(ref, rel=RTOL, abs=ATOL)


@pytest.mark.parametrize("d", [1, 8])
def test_identity_symmetry_and_reversal(rng, d):
    for _ in range(5):
        a = rng.standard_normal((int(rng.integers(1, 30)), d))
        b = rng.standard_normal((int(rng.integers(1, 30)), d))
        assert dist.frechet(a, a) == 0.0
        assert dist.frechet(a, b) == dist.frechet(b, a)
        # Reversing both curves reverses every coupling: same distance.
        assert dist.frechet(a[::-1], b[::-1]) == pytest.approx(dist.frechet(a, b), rel=RTOL)
        assert dist.frechet(a, b) > 0.0


def test_float32_and_list_inputs(rng):
    a = rng.standard_normal((9, 8)).astype(np.float32)
    b = rng.standard_normal((4, 8)).astype(np.float32)
    expected = dist.frechet_reference(a.astype(np.float64), b.astype(np.float64))
    assert dist.frechet(a, b) == pytest.approx(expected, rel=RTOL)
    assert dist.frechet(a.tolist(), b.tolist()) == pytest.approx(expected, rel=RTOL)


@pytest.mark.parametrize(
    "a, b, msg",
    [
        (np.zeros((3, 2)), np.zeros((3, 3)), "dimension mismatch"),
        (np.zeros((0, 2)), np.zeros((3, 2)), "at least one point"),
        (np.zeros(3), np.zeros((3, 1)), "shape"),
        (np.array([[0.0], [np.nan]]), np.zeros((3, 1)), "non-finite"),
    ],
)
def test_frechet_rejects_bad_input(a, b, msg):
    with pytest.raises(ValueError, match=msg):
        dist.frechet(a, b)


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, width=64)


@st.composite
def curve_pairs(draw):
    d = draw(st.integers(1, 9))
    a = draw(hnp.arrays(np.float64, (draw(st.integers(1, 12)), d), elements=finite))
    b = draw(hnp.arrays(np.float64, (draw(st.integers(1, 12)), d), elements=finite))
    return a, b


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(curve_pairs())
def test_hypothesis_frechet_equals_reference(pair):
    a, b = pair
    ref = dist.frechet_reference(a, b)
    got = dist.frechet(a, b)
    assert got == pytest.approx(ref, rel=RTOL, abs=ATOL)
    assert got == dist.frechet(b, a)
    assert dist.frechet(a, a) == 0.0
    # Bounds: at least the distance of the endpoints, at most the largest pair distance.
    ends = max(np.linalg.norm(a[0] - b[0]), np.linalg.norm(a[-1] - b[-1]))
    assert got >= ends * (1 - 1e-12)
    assert got <= np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1)).max() * (1 + 1e-12)


@st.composite
def batches(draw):
    d = draw(st.integers(1, 13))
    qs = [
        draw(hnp.arrays(np.float64, (draw(st.integers(1, 12)), d), elements=finite))
        for _ in range(draw(st.integers(1, 3)))
    ]
    n_refs = draw(st.integers(1, 2 * dist.LANES + 3))
    seed = draw(st.integers(0, 2**32 - 1))
    return qs, n_refs, seed


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_hypothesis_batched_equals_reference(batch):
    qs, n_refs, seed = batch
    rng = np.random.default_rng(seed)
    d = qs[0].shape[1]
    # References near the queries' scale, plus one query itself (distance 0 on that pair).
    scale = max(1.0, float(np.abs(np.concatenate(qs)).max()))
    rs = [c * scale for c in curves(rng, n_refs, d, 1, 9)] + [qs[0]]
    ref = reference_matrix(qs, rs)
    np.testing.assert_allclose(dist.pairwise_frechet(qs, rs), ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(dist.average_frechet(qs, rs), ref.mean(axis=1), rtol=RTOL, atol=ATOL)
    assert dist.pairwise_frechet(qs, rs)[0, -1] == 0.0


# --------------------------------------------------------------------------------------
# Batched kernels
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("d", [1, 2, 4, 5, 8, 9, 12, 16, 17])
def test_pairwise_matches_reference(rng, d):
    qs = curves(rng, 5, d)
    # More references than one lane group, with unequal lengths: exercises padding.
    rs = curves(rng, dist.LANES + 7, d)
    ref = reference_matrix(qs, rs)
    got = dist.pairwise_frechet(qs, rs)
    assert got.shape == (5, dist.LANES + 7) and got.dtype == np.float64
    np.testing.assert_allclose(got, ref, rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("d", [1, 8, 12])
def test_average_is_mean_of_pairwise_and_of_frechet(rng, d):
    qs = curves(rng, 6, d, 1, 20)
    rs = curves(rng, 2 * dist.LANES + 1, d, 1, 20)
    avg = dist.average_frechet(qs, rs)
    pw = dist.pairwise_frechet(qs, rs)
    one = np.array([[dist.frechet(a, b) for b in rs] for a in qs])
    assert avg.shape == (6,)
    np.testing.assert_allclose(avg, pw.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(avg, one.mean(axis=1), rtol=RTOL)
    np.testing.assert_allclose(pw, one, rtol=RTOL, atol=ATOL)


def test_packed_equals_unpacked(rng):
    qs = curves(rng, 4, 8)
    rs = curves(rng, 21, 8)
    qflat, qoff = dist.pack(qs)
    rflat, roff = dist.pack(rs)
    assert qflat.shape == (sum(len(c) for c in qs), 8) and qflat.dtype == np.float64
    assert qoff.dtype == np.int64 and qoff[0] == 0 and qoff[-1] == len(qflat)
    for k, c in enumerate(qs):
        np.testing.assert_array_equal(qflat[qoff[k] : qoff[k + 1]], c)
    np.testing.assert_array_equal(
        dist.average_frechet_packed(qflat, qoff, rflat, roff), dist.average_frechet(qs, rs)
    )
    np.testing.assert_array_equal(
        dist.pairwise_frechet_packed(qflat, qoff, rflat, roff), dist.pairwise_frechet(qs, rs)
    )


def test_results_do_not_depend_on_threads(rng):
    qs = curves(rng, 7, 8)
    rs = curves(rng, 40, 8)
    one = dist.average_frechet(qs, rs, threads=1)
    every = dist.average_frechet(qs, rs, threads=numba.config.NUMBA_NUM_THREADS)
    np.testing.assert_array_equal(one, every)
    before = dist.get_threads()
    dist.pairwise_frechet(qs, rs, threads=1)
    assert dist.get_threads() == before  # the override is undone


def test_set_threads_round_trip():
    before = dist.get_threads()
    prev = dist.set_threads(1)
    try:
        assert prev == before and dist.get_threads() == 1
    finally:
        dist.set_threads(before)
    with pytest.raises(ValueError):
        dist.set_threads(0)


def test_batched_known_case_and_order(rng):
    a = np.array([[0.0], [1.0], [2.0]])
    b = np.array([[0.0], [2.0]])
    c = np.array([[5.0]])
    pw = dist.pairwise_frechet([a, c], [b, c, a])
    expected = [[1.0, 5.0, 0.0], [5.0, 0.0, 5.0]]
    np.testing.assert_allclose(pw, expected, rtol=1e-14)
    np.testing.assert_allclose(dist.average_frechet([a, c], [b, c, a]), [2.0, 10.0 / 3.0])


def test_empty_queries_and_bad_batches(rng):
    rs = curves(rng, 3, 2)
    assert dist.average_frechet([], rs).shape == (0,)
    assert dist.pairwise_frechet([], rs).shape == (0, 3)
    with pytest.raises(ValueError, match="dimension"):
        dist.pairwise_frechet(curves(rng, 2, 3), rs)
    with pytest.raises(ValueError, match="at least one curve"):
        dist.average_frechet(rs, [])
    with pytest.raises(ValueError, match="expected 2"):
        dist.pack([np.zeros((2, 2)), np.zeros((2, 3))])
    flat, off = dist.pack(rs)
    with pytest.raises(ValueError, match="offsets"):
        dist.average_frechet_packed(flat, off[:-1], flat, off)
