import numpy as np
import pytest

from components.attacks import (
    ATTACKS,
    OPPOSITE,
    CostScale,
    RewardGradientAttack,
    local_window,
    make_attack,
    select_trajectories,
)
from components.experts import HeuristicExpert
from components.types import partition_bounds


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
    atk = RewardGradientAttack(
        grad=reward_model,
        expert=expert,
        scale=CostScale.fit(heuristic_pool),
        flip_frac=0.3,
        copy_state=copy_state,
    )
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
    atk = make_attack(
        name,
        expert=HeuristicExpert(),
        scale=CostScale.fit(heuristic_pool),
        reward_model=reward_model,
    )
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


def _local_attack(name, pool, reward_model, n_partitions=5, flip_frac=0.5):
    return make_attack(
        name,
        expert=HeuristicExpert(),
        scale=CostScale.fit(pool),
        reward_model=reward_model,
        flip_frac=flip_frac,
        locality="partition",
        n_partitions=n_partitions,
    )


@pytest.mark.parametrize("name", ATTACKS)
@pytest.mark.parametrize("n_partitions", [1, 5])
def test_localized_attack_stays_in_one_partition(name, n_partitions, heuristic_pool, reward_model):
    """Every altered step of a localized attack lies in one contiguous window inside one
    partition, the window covers flip_frac of that partition (twice that for the swap,
    which uses two steps a flip), and nothing outside it changes."""
    frac = 0.4
    atk = _local_attack(name, heuristic_pool, reward_model, n_partitions, frac)
    demos, mods = atk.apply(heuristic_pool, 0.5, np.random.default_rng(7))
    assert len(mods) == round(0.5 * len(heuristic_pool))
    by_id = {t.id: t for t in heuristic_pool}
    for m in mods:
        clean, dirty = by_id[m.traj_id], demos[m.traj_id]
        T = len(clean)
        b = partition_bounds(T, n_partitions)
        touched = np.union1d(m.steps, m.src_steps[m.src_steps >= 0])
        parts = np.searchsorted(b, touched, side="right") - 1
        assert len(set(parts.tolist())) == 1
        p = int(parts[0])
        L = int(b[p + 1] - b[p])
        w = int(np.ceil(frac * L))
        if name == "reward-gradient-swap":
            w = min(L, 2 * w)
        lo, hi = int(touched.min()), int(touched.max()) + 1
        assert hi - lo <= w and b[p] <= lo and hi <= b[p + 1]
        if name == "reward-gradient":  # every step of the window relabelled
            assert np.array_equal(np.sort(m.steps), np.arange(lo, lo + w))
        outside = np.ones(T, dtype=bool)
        outside[lo:hi] = False
        assert np.array_equal(dirty.acts[outside], clean.acts[outside])
        assert np.array_equal(dirty.rews[outside], clean.rews[outside])
        assert np.array_equal(dirty.obs[:T][outside], clean.obs[:T][outside])


def test_localized_reward_gradient_takes_the_window_of_most_gradient_mass(
    heuristic_pool, reward_model
):
    """Brute force over every window of every partition: the attack's window has the
    largest gradient sum (the earliest among equals)."""
    n, frac = 5, 0.3
    atk = _local_attack("reward-gradient", heuristic_pool, reward_model, n, frac)
    for t in heuristic_pool[:8]:
        _, m = atk.modify(t, 1.0)
        g = reward_model.grad_norms(t)
        b = partition_bounds(len(t), n)
        best = (-np.inf, None)
        for p in range(n):
            L = int(b[p + 1] - b[p])
            w = int(np.ceil(frac * L))
            for s in range(int(b[p]), int(b[p + 1]) - w + 1):
                total = g[s : s + w].sum()
                if total > best[0] + 1e-9 * abs(best[0] if np.isfinite(best[0]) else 1):
                    best = (total, (s, s + w))
        assert (int(m.steps.min()), int(m.steps.max()) + 1) == best[1]


def test_local_window_random_draws_cover_every_partition():
    rng = np.random.default_rng(0)
    b = partition_bounds(100, 4)
    seen = set()
    for _ in range(200):
        lo, hi = local_window(100, 4, 0.5, rng=rng)
        p = int(np.searchsorted(b, lo, side="right") - 1)
        assert hi <= b[p + 1] and hi - lo == 13  # ceil(0.5 * 25)
        seen.add(p)
    assert seen == {0, 1, 2, 3}


@pytest.mark.parametrize("kw", [{"locality": "window"}, {"locality": ""}, {"n_partitions": 0}])
def test_bad_locality(kw, heuristic_pool):
    with pytest.raises(ValueError, match=r"locality|n_partitions"):
        make_attack(
            "action-noise", expert=HeuristicExpert(), scale=CostScale.fit(heuristic_pool), **kw
        )


def test_trajectory_locality_is_the_default(heuristic_pool, reward_model):
    """The default form is unchanged by the locality option: the same demonstrations and
    modifications with and without naming it."""
    kw = dict(
        expert=HeuristicExpert(), scale=CostScale.fit(heuristic_pool), reward_model=reward_model
    )
    for name in ATTACKS:
        a, b = make_attack(name, **kw), make_attack(name, locality="trajectory", **kw)
        da, ma = a.apply(heuristic_pool, 0.5, np.random.default_rng(1))
        db, mb = b.apply(heuristic_pool, 0.5, np.random.default_rng(1))
        assert ma == mb and all(x == y for x, y in zip(da, db, strict=True))
