"""Seeded evaluation and its statistics (components.evaluation)."""

import numpy as np
import pytest

from components.evaluation import EVAL_SEED_BASE, MAX_TRAIN_SEED, eval_seeds, evaluate
from components.experts import HeuristicExpert


def test_evaluation_seeds_disjoint_from_training():
    seeds = eval_seeds(100)
    assert min(seeds) == EVAL_SEED_BASE > MAX_TRAIN_SEED
    with pytest.raises(ValueError):
        eval_seeds(0)


def test_evaluate_heuristic_table1_stats():
    st, eps = evaluate(HeuristicExpert(), 6, return_episodes=True)
    rets = np.array([t.ret for t in eps])
    assert st.mean == pytest.approx(rets.mean()) and st.std == pytest.approx(rets.std())
    assert st.median == pytest.approx(np.median(rets))
    assert list(st.seeds) == eval_seeds(6)
    again = evaluate(HeuristicExpert(), 6)
    assert again == st
