import numpy as np
import pytest

from components.attacks import (
    ATTACKS,
    OPPOSITE,
    CostScale,
    RewardGradientAttack,
    make_attack,
    select_trajectories,
)
from components.experts import HeuristicExpert


@pytest.mark.parametrize("sigma", [0.0, 0.09, 0.5, 1.0])
def test_selection_fraction(sigma, rng):
    idx = select_trajectories(200, sigma, rng)
    assert len(idx) == round(sigma * 200) and len(set(idx.tolist())) == len(idx)


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_sigma_out_of_range(bad, heuristic_pool, rng):
    atk = make_attack("action-noise", expert=HeuristicExpert(), scale=CostScale.fit(heuristic_pool))
    with pytest.raises(ValueError, match="sigma must be in"):
        atk.apply(heuristic_pool, bad, rng)


@pytest.mark.parametrize("copy_state", [False, True])
def test_reward_gradient_attack_records(heuristic_pool, reward_model, copy_state):
    expert = HeuristicExpert()
    atk = RewardGradientAttack(grad=reward_model, expert=expert, scale=CostScale.fit(heuristic_pool),
                               flip_frac=0.3, copy_state=copy_state)
    demos, mods = atk.apply(heuristic_pool, 0.5, np.random.default_rng(3))
    assert len(demos) == len(heuristic_pool) and len(mods) == 20
    by_id = {t.id: t for t in heuristic_pool}
    for m in mods:
        clean, dirty = by_id[m.traj_id], demos[m.traj_id]
        assert dirty.id == clean.id and dirty.source == clean.source and dirty.seed == clean.seed
        assert m.n_steps == m.n_flips == int(np.ceil(0.3 * len(clean)))
        changed = np.flatnonzero(dirty.acts != clean.acts)
        assert set(changed.tolist()) <= set(m.steps.tolist())
        pi = expert.predict(clean.obs[:-1])
        assert np.all(m.new_acts != pi[m.steps])  # a' != Pi(s_max)
        assert np.array_equal(dirty.acts[m.steps], m.new_acts)
        assert np.array_equal(clean.acts[m.steps], m.old_acts)
        # the flipped steps are the highest-gradient ones
        g = reward_model.grad_norms(clean)
        if not copy_state:
            assert g[m.steps].min() >= np.sort(g)[-m.n_steps]
            assert np.all(m.src_steps == -1)
            assert np.array_equal(dirty.obs, clean.obs)
        else:
            assert np.all(m.src_steps >= 0)
            assert not set(m.src_steps.tolist()) & set(m.steps.tolist())  # never reuse a step
            assert np.array_equal(dirty.obs[m.steps], clean.obs[m.src_steps])
        assert m.cost > 0
    untouched = set(range(40)) - {m.traj_id for m in mods}
    assert all(demos[i] == heuristic_pool[i] for i in untouched)


@pytest.mark.parametrize("name", [a for a in ATTACKS])
def test_every_attack_is_deterministic_and_costed(name, heuristic_pool, reward_model):
    atk = make_attack(name, expert=HeuristicExpert(), scale=CostScale.fit(heuristic_pool),
                      reward_model=reward_model)
    d1, m1 = atk.apply(heuristic_pool, 0.27, np.random.default_rng(5))
    d2, m2 = atk.apply(heuristic_pool, 0.27, np.random.default_rng(5))
    assert d1 == d2 and m1 == m2
    assert len(m1) == round(0.27 * 40)
    assert all(m.cost > 0 and m.attack == name for m in m1)


def test_opposite_action_is_an_involution():
    assert np.array_equal(OPPOSITE[OPPOSITE], np.arange(4))
    assert np.all(OPPOSITE != np.arange(4))


def test_unknown_attack():
    with pytest.raises(ValueError, match="unknown attack"):
        make_attack("nope", expert=HeuristicExpert(), scale=None)  # type: ignore[arg-type]
