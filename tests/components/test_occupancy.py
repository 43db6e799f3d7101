"""The cells of the occupancy distance (components.occupancy): quantile grid and cell tree."""

from __future__ import annotations

import numpy as np
import pytest

from components.occupancy import (
    ActionTree,
    OccupancyGrid,
    cell_counts,
    occupancy_distance,
    policy_table,
)


def lunar_like_states(rng: np.random.Generator, n: int) -> np.ndarray:
    x = rng.standard_normal((n, 8))
    x[:, 6:] = rng.random((n, 2)) < 0.2  # leg contacts are 0/1
    return x


def line_grid() -> OccupancyGrid:
    # One dimension, cut points 0, 1, 2: bins x<0 | [0,1) | [1,2) | x>=2.
    return OccupancyGrid(dims=[0], edges=[[0.0, 1.0, 2.0]], binary=[False])


def test_line_grid_bins():
    grid = line_grid()
    x = np.array([-5.0, -1e-9, 0.0, 0.5, 1.0, 1.999, 2.0, 7.0])[:, None]
    np.testing.assert_array_equal(grid.cells(x), [0, 0, 1, 1, 2, 2, 3, 3])
    assert grid.radix == (4,) and grid.n_cells == 4


def test_states_outside_the_clean_range_fall_in_cells_no_clean_state_occupies(rng):
    clean = lunar_like_states(rng, 500)
    grid = OccupancyGrid.fit(clean)  # fitted on the clean set only
    occupied = set(grid.cells(clean).tolist())
    for shift in (+1e3, -1e3):
        far = clean[:50].copy()
        far[:, 0] += shift
        assert occupied.isdisjoint(grid.cells(far).tolist())
    # the clean extremes are inside the range: the top edge lies just above the largest
    top = float(clean[:, 3].max())
    bins = np.searchsorted(grid.edges[3], [top, np.nextafter(top, np.inf)], side="right")
    assert bins.tolist() == [grid.radix[3] - 2, grid.radix[3] - 1]


def test_fit_uses_quantiles_of_clean_states(rng):
    clean = lunar_like_states(rng, 4000)
    grid = OccupancyGrid.fit(clean, n_bins=4)
    assert grid.dims == tuple(range(8))
    assert grid.binary == (False,) * 6 + (True, True)
    assert grid.radix == (6,) * 6 + (2, 2)  # 4 inner bins + under/overflow; binary: 2
    assert grid.n_cells == 6**6 * 4
    for d in range(6):
        bins = np.searchsorted(grid.edges[d], clean[:, d], side="right")
        counts = np.bincount(bins, minlength=6)
        assert counts[0] == 0 and counts[5] == 0  # no clean state under/over the range
        np.testing.assert_allclose(counts[1:5], 1000, atol=2)
    cells = grid.cells(clean)
    assert cells.dtype == np.int64 and cells.min() >= 0 and cells.max() < grid.n_cells


def test_binary_dims_and_dims_selection(rng):
    clean = lunar_like_states(rng, 300)
    grid = OccupancyGrid.fit(clean, dims=[0, 6])
    a = clean[:40].copy()
    b = a.copy()
    b[:, 1:6] += 100.0  # dims not in the grid: ignored
    np.testing.assert_array_equal(grid.cells(a), grid.cells(b))
    a[:, 6] = 0.0
    b[:, 6] = 1.0  # leg contact flips: disjoint cells
    assert set(grid.cells(a).tolist()).isdisjoint(grid.cells(b).tolist())
    with pytest.raises(ValueError, match="out of range"):
        OccupancyGrid.fit(clean, dims=[8])


def test_serialisation_and_checks(rng):
    clean = lunar_like_states(rng, 200)
    grid = OccupancyGrid.fit(clean, n_bins=[2, 3, 4, 5, 6, 7, 1, 1])
    again = OccupancyGrid.from_dict(grid.to_dict())
    np.testing.assert_array_equal(again.cells(clean), grid.cells(clean))
    with pytest.raises(ValueError, match="empty"):
        grid.cells(np.zeros((0, 8)))
    with pytest.raises(ValueError, match="int64"):
        OccupancyGrid(dims=range(8), edges=[np.arange(300.0)] * 8, binary=[False] * 8)


# --------------------------------------------------------------------------------------
# Cell tree


def test_one_split_at_the_midpoint_between_the_two_actions():
    x = np.arange(10.0)[:, None]
    tree = ActionTree.fit(x, [0] * 5 + [1] * 5, n_classes=2, min_leaf=1)
    assert tree.n_leaves == 2
    assert (tree.feature[0], tree.threshold[0]) == (0, 4.5)
    # x <= threshold goes left; leaves are numbered in node order (left first)
    cells = tree.cells(np.array([[-100.0], [4.4], [4.5], [4.6], [100.0]]))
    assert cells.dtype == np.int64 and cells.tolist() == [0, 0, 0, 1, 1]


def test_splits_on_the_dimension_that_decides_the_action(rng):
    x = np.column_stack([rng.normal(size=20), np.arange(20.0)])
    y = (x[:, 1] >= 10).astype(np.int64)
    tree = ActionTree.fit(x, y, n_classes=2, min_leaf=1)
    assert (tree.feature[0], tree.threshold[0]) == (1, 9.5)
    assert tree.n_leaves == 2


def test_min_leaf_bounds_where_a_split_may_fall():
    x = np.arange(10.0)[:, None]
    y = [1] + [0] * 9
    # with one state per leaf allowed, the odd state is cut off alone
    assert ActionTree.fit(x, y, n_classes=2, min_leaf=1).threshold[0] == 0.5
    # three per leaf: Gini 3/10 * 4/9 after the third state beats 4/10 * 3/8 after the fourth
    tree = ActionTree.fit(x, y, n_classes=2, min_leaf=3)
    assert tree.threshold[0] == 2.5 and tree.n_leaves == 2


def test_ties_are_never_split():
    x = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0])[:, None]
    tree = ActionTree.fit(x, [0, 1, 0, 1, 0, 0, 0, 0], n_classes=2, min_leaf=1)
    assert tree.threshold[0] == 0.5 and tree.n_leaves == 2  # the left leaf stays impure


@pytest.mark.parametrize(
    ("kw", "leaves"),
    [
        (dict(max_depth=0), 1),  # no split at all
        (dict(min_leaf=5), 1),  # 8 states cannot make two leaves of 5
        (dict(max_depth=1), 2),
    ],
)
def test_depth_and_leaf_size_limits(kw, leaves):
    x = np.arange(8.0)[:, None]
    tree = ActionTree.fit(x, [0, 0, 1, 1, 2, 2, 3, 3], n_classes=4, **{"min_leaf": 1, **kw})
    assert tree.n_leaves == leaves
    assert set(tree.cells(x).tolist()) == set(range(leaves))


def test_a_pure_set_is_one_leaf_and_a_full_tree_has_pure_leaves(rng):
    x = rng.normal(size=(50, 3))
    assert ActionTree.fit(x, np.full(50, 2), n_classes=4).n_leaves == 1
    y = (x[:, 0] > 0).astype(np.int64) + 2 * (x[:, 2] > 0.5)
    tree = ActionTree.fit(x, y, n_classes=4, min_leaf=1, max_depth=20)
    cells = tree.cells(x)
    for leaf in range(tree.n_leaves):
        assert len(set(y[cells == leaf].tolist())) == 1


def test_tree_fit_rejects_mismatched_data():
    with pytest.raises(ValueError, match="matching"):
        ActionTree.fit(np.zeros((3, 2)), [0, 1], n_classes=2)
    with pytest.raises(ValueError, match="non-empty"):
        ActionTree.fit(np.zeros((0, 2)), [], n_classes=2)


# --------------------------------------------------------------------------------------
# The learner's occupancy distance on state-action keys (cell * 4 + action)

# clean: cell 0 plays actions 0, 0, 0, 1; cell 1 plays action 2 four times
CLEAN_KEYS = np.array([0, 0, 0, 1, 6, 6, 6, 6])
PRIOR = np.array([4.0, 2.0, 5.0, 1.0]) / 12  # (action totals + 1) / (8 + 4)


def test_counts_and_policy_table_by_hand():
    counts = cell_counts(CLEAN_KEYS)
    assert counts == {0: 3, 1: 1, 6: 4}
    table, prior = policy_table(counts, smoothing=0.0)
    np.testing.assert_allclose(prior, PRIOR, rtol=0, atol=1e-15)
    assert sorted(table) == [0, 1]
    np.testing.assert_array_equal(table[0], [0.75, 0.25, 0.0, 0.0])
    np.testing.assert_array_equal(table[1], [0.0, 0.0, 1.0, 0.0])
    table, _ = policy_table(counts, smoothing=1.0)  # pulled towards the prior by one count
    np.testing.assert_allclose(table[1], (np.array([0, 0, 4, 0]) + PRIOR) / 5, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    ("keys", "expected"),
    [
        (CLEAN_KEYS, 0.0),  # the clean visitation itself
        (np.concatenate([CLEAN_KEYS, CLEAN_KEYS]), 0.0),  # only frequencies count
        (np.array([6, 6]), 0.0),  # the clean action in a clean cell
        (np.array([7]), 1.0),  # cell 1 with action 3: 1/2 (|0 - 1| + |1 - 0|)
        (np.array([0, 7]), 0.625),  # 1/2 (0.25 + 0.25 + 2) / 2
        (np.array([20, 20]), 2 / 3),  # an unseen cell gets the prior: 1/2 * (32 / 12) / 2
    ],
)
def test_occupancy_distance_by_hand(keys, expected):
    table, prior = policy_table(cell_counts(CLEAN_KEYS), smoothing=0.0)
    assert occupancy_distance(keys, table, prior) == pytest.approx(expected, abs=1e-15)


def test_smoothing_moves_the_distance_of_a_clean_step():
    table, prior = policy_table(cell_counts(CLEAN_KEYS), smoothing=1.0)
    # pi(. | cell 1) = [4, 2, 53, 1] / 60: 1/2 (4 + 2 + 7 + 1) / 60
    assert occupancy_distance(np.array([6]), table, prior) == pytest.approx(7 / 60, abs=1e-15)
