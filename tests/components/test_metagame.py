"""The meta-game solver and exploitability (components.metagame), checked against nashpy."""

import math

import nashpy
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.metagame import Exploitability, exploitability, solve_zero_sum


def _nashpy_value(a):
    row, col = nashpy.Game(a).linear_program()
    return float(row @ a @ col)


SHAPES = [(1, 1), (1, 5), (5, 1), (2, 2), (3, 3), (4, 6), (6, 4), (7, 7)]


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("seed", range(3))
def test_solver_matches_nashpy_on_random_games(shape, seed):
    a = np.random.default_rng(seed).normal(size=shape) * 3.0
    res = solve_zero_sum(a)
    assert res.value == pytest.approx(_nashpy_value(a), abs=1e-6)
    assert exploitability(a, res.row_strategy, res.col_strategy).total < 1e-6
    assert res.row_strategy.shape == (shape[0],) and res.col_strategy.shape == (shape[1],)
    assert res.row_strategy.min() >= 0 and res.row_strategy.sum() == pytest.approx(1.0, abs=1e-12)
    assert res.col_strategy.min() >= 0 and res.col_strategy.sum() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_solver_matches_vertex_enumeration(seed):
    # every equilibrium nashpy enumerates has the value we find
    a = np.random.default_rng(100 + seed).normal(size=(3, 4))
    values = [float(r @ a @ c) for r, c in nashpy.Game(a).vertex_enumeration()]
    assert values
    assert values == pytest.approx([solve_zero_sum(a).value] * len(values), abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 6).flatmap(
        lambda m: st.integers(1, 6).flatmap(
            lambda n: st.lists(
                st.lists(st.integers(-10, 10), min_size=n, max_size=n), min_size=m, max_size=m
            )
        )
    )
)
def test_solver_on_degenerate_integer_games(rows):
    a = np.array(rows, dtype=float)
    res = solve_zero_sum(a)
    assert res.value == pytest.approx(_nashpy_value(a), abs=1e-6)
    assert exploitability(a, res.row_strategy, res.col_strategy).total < 1e-6


def test_solver_on_lunar_lander_scale_payoffs():
    # learner mean rewards (rows: learners, cols: sigma), roughly Table 1 magnitudes
    a = np.array(
        [
            [255.4, 249.3, 223.2, 12.6, -223.1, -492.7],
            [240.0, 238.0, 230.0, 150.0, 20.0, -100.0],
            [200.0, 199.0, 198.0, 190.0, 150.0, 80.0],
        ]
    )
    res = solve_zero_sum(a)
    assert res.value == pytest.approx(_nashpy_value(a), abs=1e-6)
    assert exploitability(a, res.row_strategy, res.col_strategy).total < 1e-6


def test_matching_pennies():
    res = solve_zero_sum(np.array([[1.0, -1.0], [-1.0, 1.0]]))
    assert res.value == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(res.row_strategy, [0.5, 0.5], atol=1e-9)
    np.testing.assert_allclose(res.col_strategy, [0.5, 0.5], atol=1e-9)


def test_rock_paper_scissors():
    rps = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
    res = solve_zero_sum(rps)
    assert res.value == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(res.row_strategy, [1 / 3] * 3, atol=1e-9)
    np.testing.assert_allclose(res.col_strategy, [1 / 3] * 3, atol=1e-9)


def test_dominated_strategies_get_zero_probability():
    a = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0], [-2.0, -2.0, -2.0]])
    res = solve_zero_sum(a)
    assert res.row_strategy[3] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(res.row_strategy[:3], [1 / 3] * 3, atol=1e-9)
    # the column player (minimiser) never plays a column dominated by another
    b = np.array([[3.0, 1.0, 4.0], [1.0, 3.0, 5.0]])
    res = solve_zero_sum(b)
    assert res.col_strategy[2] == pytest.approx(0.0, abs=1e-12)
    assert res.value == pytest.approx(2.0, abs=1e-9)
    np.testing.assert_allclose(res.row_strategy, [0.5, 0.5], atol=1e-9)


def test_pure_saddle_point_and_vectors():
    res = solve_zero_sum(np.array([[1.0, 2.0, 3.0]]))
    assert (res.value, res.row_strategy.tolist()) == (1.0, [1.0])
    np.testing.assert_allclose(res.col_strategy, [1.0, 0.0, 0.0], atol=1e-12)
    res = solve_zero_sum([[1.0], [5.0], [3.0]])
    assert res.value == 5.0 and res.col_strategy.tolist() == [1.0]
    np.testing.assert_allclose(res.row_strategy, [0.0, 1.0, 0.0], atol=1e-12)


def test_constant_game():
    res = solve_zero_sum(np.full((2, 3), -7.5))
    assert res.value == -7.5
    assert exploitability(np.full((2, 3), -7.5), res.row_strategy, res.col_strategy).total == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_solver_is_affine_invariant(seed):
    a = np.random.default_rng(seed).normal(size=(4, 5))
    base = solve_zero_sum(a)
    moved = solve_zero_sum(a * 250.0 - 400.0)
    assert moved.value == pytest.approx(base.value * 250.0 - 400.0, abs=1e-6)
    neg = solve_zero_sum(-a.T)  # swap the players' roles
    assert neg.value == pytest.approx(-base.value, abs=1e-9)


def test_result_arrays_are_read_only():
    res = solve_zero_sum(np.eye(2))
    with pytest.raises(ValueError):
        res.row_strategy[0] = 1.0


@pytest.mark.parametrize("payoff", [np.array([[1.0, math.nan]]), np.array([[math.inf, 0.0]])])
def test_solver_rejects_nan_and_infinity(payoff):
    with pytest.raises(ValueError, match="NaN or infinite"):
        solve_zero_sum(payoff)
    with pytest.raises(ValueError, match="NaN or infinite"):
        exploitability(payoff, [1.0], [0.5, 0.5])


@pytest.mark.parametrize(
    "payoff",
    [
        np.array([[1.0, math.nan]]),
        np.array([[math.inf, 0.0]]),
        np.zeros((0, 3)),
        np.zeros(3),
        np.zeros((2, 2, 2)),
        [["a", "b"]],
    ],
)
def test_solver_rejects(payoff):
    with pytest.raises(ValueError):
        solve_zero_sum(payoff)


def test_exploitability_known_values():
    pennies = np.array([[1.0, -1.0], [-1.0, 1.0]])
    e = exploitability(pennies, [1.0, 0.0], [0.5, 0.5])
    assert isinstance(e, Exploitability)
    assert (e.row_gain, e.col_gain, e.total) == (0.0, 1.0, 1.0)
    e = exploitability(pennies, [1.0, 0.0], [1.0, 0.0])
    assert (e.row_gain, e.col_gain) == (0.0, 2.0)
    e = exploitability(pennies, [0.5, 0.5], [1.0, 0.0])
    assert (e.row_gain, e.col_gain) == (1.0, 0.0)
    e = exploitability(np.array([[3.0, 1.0], [0.0, 2.0]]), [0.0, 1.0], [0.25, 0.75])
    # A q = [1.5, 1.5], p A q = 1.5, p A = [0, 2]
    assert (e.row_gain, e.col_gain) == (0.0, 1.5)
    assert exploitability(pennies, [0.5, 0.5], [0.5, 0.5]).total == 0.0


@pytest.mark.parametrize(
    ("row", "col"),
    [
        ([1.0], [0.5, 0.5]),
        ([0.5, 0.5], [0.5, 0.5, 0.0]),
        ([1.5, -0.5], [0.5, 0.5]),
        ([0.4, 0.4], [0.5, 0.5]),
        ([math.nan, 1.0], [0.5, 0.5]),
    ],
)
def test_exploitability_rejects(row, col):
    with pytest.raises(ValueError):
        exploitability(np.eye(2), row, col)


def test_bootstrap_of_identical_seeds_never_moves_the_equilibrium():
    from components.metagame import bootstrap_nash

    game = np.array([[3.0, 1.0], [2.0, 2.5]])  # a mixed equilibrium
    b = bootstrap_nash(np.stack([game, game, game]), n_boot=50)
    assert b.support_stable == 1.0
    v = solve_zero_sum(game).value
    assert b.value_ci95 == pytest.approx((v, v))
    assert b.row_in_support == (1.0, 1.0) and b.col_in_support == (1.0, 1.0)


def test_bootstrap_sees_seeds_that_disagree_on_the_best_strategy():
    """Seed A makes learner strategy 0 dominant, seed B strategy 1: a resample drawing one
    seed twice has a pure equilibrium on that seed's strategy, so the support of all seeds
    (whatever it is) cannot hold in every resample, and each strategy is sometimes in it."""
    from components.metagame import bootstrap_nash

    a = np.array([[10.0, 10.0], [0.0, 0.0]])
    b = np.array([[0.0, 0.0], [12.0, 12.0]])
    res = bootstrap_nash(np.stack([a, b]), n_boot=400, seed=1)
    assert 0.0 < res.support_stable < 1.0
    assert all(0.0 < f for f in res.row_in_support)
    lo, hi = res.value_ci95
    assert lo <= 6.0 <= hi and hi - lo >= 4.0  # from the seeds' values 10, 6 and 12


def test_bootstrap_needs_one_matrix_per_seed():
    from components.metagame import bootstrap_nash

    with pytest.raises(ValueError, match="one payoff matrix per seed"):
        bootstrap_nash(np.zeros((2, 2)))
