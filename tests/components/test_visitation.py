"""The true occupancy-measure distance v and the AUC used to compare the scores: their
values follow from their definitions on hand-made visitations and scores."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from components.detection import auc
from components.occupancy import cell_counts, occupancy_distance, policy_table, visitation_distance
from components.types import N_ACTIONS


def _key(cell: int, action: int) -> int:
    return cell * N_ACTIONS + action


def test_the_same_visitation_is_at_distance_zero_and_disjoint_cells_at_one():
    clean = np.array([_key(0, 1)] * 3 + [_key(1, 2)] * 1)
    assert visitation_distance(clean, cell_counts(clean)) == pytest.approx(0.0)
    assert visitation_distance(np.array([_key(5, 0)] * 4), cell_counts(clean)) == pytest.approx(1.0)


def test_a_shift_of_the_states_is_seen_by_v_and_not_by_o():
    """T_C visits cells 0 and 1 equally, always with action 1 in cell 0 and 2 in cell 1. A
    partition that stays in cell 0, acting as T_C does there, has the clean policy's actions
    (o = 0) but half of its visitation mass misplaced (v = 1/2)."""
    clean = np.array([_key(0, 1)] * 50 + [_key(1, 2)] * 50)
    table, prior = policy_table(cell_counts(clean), smoothing=0.0)
    shifted = np.array([_key(0, 1)] * 40)
    assert occupancy_distance(shifted, table, prior) == pytest.approx(0.0)
    assert visitation_distance(shifted, cell_counts(clean)) == pytest.approx(0.5)
    # a wrong action in the cells T_C visits moves both
    wrong = np.array([_key(0, 3)] * 20 + [_key(1, 2)] * 20)
    assert occupancy_distance(wrong, table, prior) == pytest.approx(0.5)
    assert visitation_distance(wrong, cell_counts(clean)) == pytest.approx(0.5)


def test_empty_visitations_are_refused():
    with pytest.raises(ValueError, match="empty partition"):
        visitation_distance(np.array([], np.int64), {0: 1})
    with pytest.raises(ValueError, match="no visits"):
        visitation_distance(np.array([0]), {})


def test_auc_is_the_probability_a_modified_score_beats_a_clean_one():
    rng = np.random.default_rng(3)
    clean = rng.integers(0, 6, 40).astype(float)  # many ties
    modified = rng.integers(2, 9, 25).astype(float)
    pairs = list(itertools.product(modified, clean))
    brute = sum(1.0 if m > c else 0.5 if m == c else 0.0 for m, c in pairs) / len(pairs)
    assert auc(clean, modified) == pytest.approx(brute)
    assert auc([0, 1], [2, 3]) == 1.0 and auc([2, 3], [0, 1]) == 0.0
    assert auc([1, 1], [1]) == 0.5
    assert np.isnan(auc([], [1.0]))
