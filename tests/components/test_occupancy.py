"""The cells of the occupancy distance (components.occupancy): quantile grid and cell tree."""

from __future__ import annotations

import numpy as np
import pytest

from components.occupancy import OccupancyGrid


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
