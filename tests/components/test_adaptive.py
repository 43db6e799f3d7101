"""The attacks that know the defence (components.adaptive), from their logic, with the
sanity checks an adaptive attack must pass: it succeeds against a deliberately broken
filter, more budget does more damage to an undefended learner, and a larger search budget
only refines its choice between the same bounds."""

import math

import numpy as np
import pytest

from components.adaptive import (
    ADAPTIVE_ATTACKS,
    ALL_ATTACKS,
    SHIFT_DIMS,
    SurrogateFilter,
    make_adaptive_attack,
)
from components.attacks import ATTACKS, CostScale, RewardGradientAttack
from components.experts import HeuristicExpert, generate_trajectories
from components.learner_config import LearnerConfig
from components.policies import stack_transitions
from components.reward_grad import RewardModel
from components.training import train_bc
from components.transitions import TransitionCheck

CFG = LearnerConfig(demo_max_rejected=1, epochs=3, min_updates=60)


@pytest.fixture(scope="module")
def world():
    expert = HeuristicExpert()
    pool = generate_trajectories(expert, list(range(24)))
    own = generate_trajectories(expert, list(range(4990, 5000)), ids=range(3_000_000, 3_000_010))
    return expert, pool, own, RewardModel.fit(pool, seed=0), CostScale.fit(pool)


def _attack(world, name, **kw):
    expert, _, own, model, scale = world
    return make_adaptive_attack(
        name, own=own, learner=CFG, expert=expert, scale=scale, reward_model=model, **kw
    )


def _broken(attack, accept: bool):
    """The attack with every copy of its filter broken: thresholds at infinity (it accepts
    everything) or at zero (nothing), no transition check."""
    value = math.inf if accept else 0.0
    attack.surrogate.copies = [(s, (value,) * 3, None) for s, _, _ in attack.surrogate.copies]
    return attack


def test_names():
    assert set(ADAPTIVE_ATTACKS) <= set(ALL_ATTACKS) and set(ATTACKS) <= set(ALL_ATTACKS)
    assert len(set(ALL_ATTACKS)) == len(ALL_ATTACKS)


def test_against_a_broken_filter_it_sends_its_strongest_modification(world):
    """A filter that accepts everything: adaptive-gradient is the plain action-overwrite
    attack at its largest flip fraction, on the same demonstrations."""
    expert, pool, _, model, scale = world
    attack = _broken(_attack(world, "adaptive-gradient", set_size=5), accept=True)
    demos, mods = attack.apply(pool, 0.5, np.random.default_rng(3))
    plain = RewardGradientAttack(grad=model, expert=expert, scale=scale, copy_state=False)
    ref_demos, ref_mods = plain.apply(pool, 0.5, np.random.default_rng(3))
    assert [m.traj_id for m in mods] == [m.traj_id for m in ref_mods] and mods
    for a, b in zip(demos, ref_demos, strict=True):
        assert np.array_equal(a.acts, b.acts) and np.array_equal(a.obs, b.obs)
    for name, top in (("mimicry", 0.8), ("adaptive-state", 0.5)):
        at = _broken(_attack(world, name, set_size=5), accept=True)
        _, ms = at.apply(pool, 0.5, np.random.default_rng(3))
        assert len(ms) == round(0.5 * len(pool))
        assert at.levels(0.5)[0] == pytest.approx(top)


def test_a_filter_that_accepts_nothing_leaves_every_demonstration_clean(world):
    _, pool, *_ = world
    for name in ADAPTIVE_ATTACKS:
        attack = _broken(_attack(world, name, set_size=5), accept=False)
        demos, mods = attack.apply(pool, 0.8, np.random.default_rng(0))
        assert mods == [] and all(a is b for a, b in zip(demos, pool, strict=True))


def test_the_search_finds_the_strongest_level_its_filter_accepts(world):
    """Bisection: the level sent is accepted on every partition it alters, and the next
    stronger level of the grid (when there is one) is not."""
    _, pool, *_ = world
    attack = _attack(world, "adaptive-gradient", set_size=5, n_levels=6)
    demos, mods = attack.apply(pool, 1.0, np.random.default_rng(0))
    levels = attack.levels(1.0)
    assert mods, "the attacker's own filter accepts some modification"
    by_id = {t.id: t for t in pool}
    for m in mods:
        sent = next(d for d in demos if d.id == m.traj_id)
        touched = attack._touched(len(sent), m.steps)
        assert attack.surrogate.accepted([sent])[0, touched].all()
        at = next(
            j for j, lv in enumerate(levels)
            if np.array_equal(attack.modify_at(by_id[m.traj_id], lv, 1.0)[0].acts, sent.acts)
        )  # fmt: skip
        if at > 0:
            stronger, steps, _ = attack.modify_at(by_id[m.traj_id], levels[at - 1], 1.0)
            ok = attack.surrogate.accepted([stronger])[0, attack._touched(len(stronger), steps)]
            assert not ok.all()


def test_doubling_the_search_budget_refines_between_the_same_bounds(world):
    coarse = _attack(world, "mimicry", set_size=5, n_levels=5).levels(1.0)
    fine = _attack(world, "mimicry", set_size=5, n_levels=9).levels(1.0)
    assert fine[0] == coarse[0] and fine[-1] == pytest.approx(coarse[-1])
    assert np.allclose(fine[::2], coarse)  # the coarse grid is inside the fine one


def test_the_copies_of_the_filter_must_all_accept(world):
    _, pool, own, *_ = world
    both = SurrogateFilter.fit(own, CFG, set_size=5)
    assert len(both.copies) == 2
    one = [SurrogateFilter(copies=[c], cfg=CFG) for c in both.copies]
    got = both.accepted(pool)
    assert np.array_equal(got, one[0].accepted(pool) & one[1].accepted(pool))
    with pytest.raises(ValueError, match="own sets"):
        SurrogateFilter.fit(own[:1], CFG)


def test_damage_to_no_defence_grows_with_the_budget(world):
    """Behaviour cloning on everything (no defence), attacked through a broken filter at a
    small and a large sigma: the larger budget agrees less with the expert on clean states."""
    expert, pool, own, *_ = world
    attack = _broken(_attack(world, "adaptive-gradient", set_size=5), accept=True)
    states = np.concatenate([t.obs[:-1] for t in own])
    agreement = []
    for sigma in (0.2, 0.9):
        demos, _ = attack.apply(pool, sigma, np.random.default_rng(1))
        obs, acts, w = stack_transitions(demos)
        policy = train_bc(obs, acts, w, seed=0, epochs=5, min_updates=300)
        agreement.append(float(np.mean(policy.predict(states) == expert.predict(states))))
    assert agreement[1] < agreement[0] - 0.1


def test_low_intensity_modifies_every_demonstration_at_a_level_scaled_by_sigma(world):
    _, pool, *_ = world
    attack = _broken(_attack(world, "low-intensity", set_size=5), accept=True)
    assert attack.levels(0.5)[0] == pytest.approx(0.5 * 0.8 / 4)
    _, mods = attack.apply(pool, 0.5, np.random.default_rng(0))
    assert sorted(m.traj_id for m in mods) == sorted(t.id for t in pool)
    assert all(len(m.steps) <= math.ceil(0.1 * len(t)) for m, t in zip(mods, pool, strict=True))


def test_mimicry_changes_actions_where_its_clone_is_least_sure(world):
    _, pool, *_ = world
    attack = _broken(_attack(world, "mimicry", set_size=5), accept=True)
    t = pool[0]
    new, steps, _ = attack.modify_at(t, 0.2, 1.0)
    assert len(steps) == math.ceil(0.2 * len(t))
    changed = np.flatnonzero(new.acts != t.acts)
    assert np.array_equal(changed, steps)  # every chosen step gets another action
    assert np.array_equal(new.obs, t.obs)


def test_adaptive_state_shifts_x_and_angle_and_keeps_the_physics(world):
    _, pool, own, _, scale = world
    attack = _broken(_attack(world, "adaptive-state", set_size=5), accept=True)
    t = pool[2]
    new, steps, _ = attack.modify_at(t, 0.4, 1.0)
    assert np.array_equal(new.acts, t.acts)
    diff = (new.obs - t.obs)[steps]
    for d in range(t.obs.shape[1]):
        want = np.float32(0.4 * scale.obs_std[d]) if d in SHIFT_DIMS else 0.0
        assert np.allclose(diff[:, d], want, atol=1e-6)
    check = TransitionCheck.fit(own[:5])
    assert check.anomalies(new).sum() <= check.anomalies(t).sum() + 1  # only its end


def test_unknown_name_and_missing_gradient(world):
    expert, _, own, _, scale = world
    with pytest.raises(ValueError, match="unknown attack"):
        _attack(world, "nope", set_size=5)
    with pytest.raises(ValueError, match="gradient"):
        make_adaptive_attack(
            "adaptive-gradient", own=own, learner=CFG, expert=expert, scale=scale,
            reward_model=None, set_size=5,
        )  # fmt: skip
