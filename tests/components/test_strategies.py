import json
import math

import nashpy
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.metagame import Exploitability, exploitability, solve_zero_sum
from components.strategies import (
    ACCEPT_ALL,
    DEFAULT_SIGMA_GRID,
    DEFAULT_THRESHOLD_GRID,
    EXPERT_STRATEGIES,
    LEARNER_STRATEGIES,
    Exp3Sigma,
    ExpertView,
    FixedSigma,
    FixedThresholds,
    HedgeThresholds,
    LearnerView,
    NoDefence,
    PaperRule,
    PaperRuleThresholds,
    RandomSigma,
    RegretMatchingSigma,
    RegretMatchingThresholds,
    expert_utility,
    learner_utility,
    make_expert_strategy,
    make_learner_strategy,
)

# --------------------------------------------------------------------------------------
# helpers: hand-made views and a deterministic fake opponent


def ev(winner, reward=0.0, sigma=0.5, rnd=0):
    return ExpertView(round=rnd, sigma=sigma, winner=winner, learner_reward=reward)


def lv(winner, reward=0.0, scales=(1.0, 1.0), rnd=0, accepted=0.5):
    return LearnerView(round=rnd, o_scale=scales[0], f_scale=scales[1], winner=winner,
                       reward=reward, accepted_fraction=accepted)


def expert_outcome(sigma, r, reward_only):
    reward = 250.0 - 700.0 * sigma + 10.0 * ((r * 7) % 5)
    winner = None if reward_only else ("expert" if sigma + 0.1 * (r % 3) > 0.4 else "learner")
    return ExpertView(r, sigma, winner, reward)


def learner_outcome(scales, r):
    o, f = scales
    if math.isinf(o):
        return LearnerView(r, o, f, "expert", -300.0 + r % 4, 1.0)
    reward = 200.0 - 150.0 * abs(math.log(o)) + 5.0 * (r % 3)
    winner = "learner" if (o + 0.25 * (r % 4)) < 1.2 else "expert"
    return LearnerView(r, o, f, winner, reward, min(1.0, o / 2))


def run_expert(s, rng, rounds, start=0, reward_only=False):
    out = []
    for r in range(start, start + rounds):
        x = s.choose(rng)
        out.append(x)
        s.update(expert_outcome(x, r, reward_only))
    return out


def run_learner(s, rng, rounds, start=0):
    out = []
    for r in range(start, start + rounds):
        x = s.choose(rng)
        out.append(x)
        s.update(learner_outcome(x, r))
    return out


EXPERT_FACTORIES = {
    "fixed": lambda: FixedSigma(0.27),
    "paper": PaperRule,
    "paper-narrow": lambda: PaperRule(start=0.3, step=0.07, lo=0.1, hi=0.6),
    "random": RandomSigma,
    "exp3": Exp3Sigma,
    "exp3-eta": lambda: Exp3Sigma(grid=(0.0, 0.4, 0.8), gamma=0.05, eta=2.0),
    "regret": RegretMatchingSigma,
    "regret-pure": lambda: RegretMatchingSigma(explore=0.0),
}
LEARNER_FACTORIES = {
    "no-defence": NoDefence,
    "fixed": lambda: FixedThresholds(0.75, 1.5),
    "fixed-inf": lambda: FixedThresholds(math.inf, 1.0),
    "paper": PaperRuleThresholds,
    "paper-pair": lambda: PaperRuleThresholds(start=(0.5, 2.0), factor=0.5, lo=0.3, hi=3.0),
    "hedge": HedgeThresholds,
    "hedge-offdiag": lambda: HedgeThresholds(grid=((0.5, 2.0), (2.0, 0.5), (math.inf, 1.0)),
                                             gamma=0.2, eta=0.3, win_weight=0.0),
    "regret": RegretMatchingThresholds,
    "regret-win": lambda: RegretMatchingThresholds(explore=0.3, win_weight=1.0),
}


def expert_bounds(s):
    if hasattr(s, "grid"):
        return lambda x: x in s.grid
    if isinstance(s, PaperRule):
        return lambda x: s.lo <= x <= s.hi
    return lambda x: x == s.sigma


def learner_bounds(s):
    if hasattr(s, "grid"):
        return lambda x: x in s.grid
    if isinstance(s, PaperRuleThresholds):
        return lambda x: all(s.lo <= v <= s.hi for v in x)
    return lambda x: x == s.choose(np.random.default_rng(0))


# --------------------------------------------------------------------------------------
# views and utilities


def test_views_are_frozen_and_converted():
    v = ExpertView(np.int64(3), np.float64(0.27), "expert", np.float32(12.5))
    assert (type(v.round), type(v.sigma), type(v.learner_reward)) == (int, float, float)
    with pytest.raises(AttributeError):
        v.sigma = 0.3  # type: ignore[misc]
    w = lv("learner", scales=ACCEPT_ALL)
    assert w.o_scale == math.inf and w.f_scale == math.inf


@pytest.mark.parametrize("kw", [
    dict(winner="bob"), dict(sigma=1.5), dict(sigma=math.nan), dict(sigma=-0.1),
    dict(learner_reward=math.nan), dict(learner_reward=math.inf), dict(round=-1),
])
def test_expert_view_rejects(kw):
    base = dict(round=0, sigma=0.5, winner="expert", learner_reward=0.0)
    with pytest.raises(ValueError):
        ExpertView(**{**base, **kw})


@pytest.mark.parametrize("kw", [
    dict(winner=None), dict(winner="draw"), dict(o_scale=0.0), dict(f_scale=-1.0),
    dict(o_scale=math.nan), dict(reward=math.nan), dict(accepted_fraction=1.5),
    dict(accepted_fraction=math.nan), dict(round=-2),
])
def test_learner_view_rejects(kw):
    base = dict(round=0, o_scale=1.0, f_scale=1.0, winner="learner", reward=0.0,
                accepted_fraction=0.5)
    with pytest.raises(ValueError):
        LearnerView(**{**base, **kw})


@pytest.mark.parametrize(("winner", "reward", "u"), [
    ("expert", 300.0, 1.0), ("learner", -700.0, 0.0),
    (None, 320.0, 0.0), (None, -800.0, 1.0), (None, -240.0, 0.5),
    (None, 1000.0, 0.0), (None, -5000.0, 1.0), (None, 40.0, 0.25),
])
def test_expert_utility(winner, reward, u):
    assert expert_utility(ev(winner, reward)) == pytest.approx(u, abs=1e-15)


@pytest.mark.parametrize(("winner", "reward", "w", "u"), [
    ("learner", 320.0, 0.5, 1.0), ("expert", -800.0, 0.5, 0.0),
    ("learner", -240.0, 0.5, 0.75), ("expert", -240.0, 0.5, 0.25),
    ("expert", 5000.0, 0.5, 0.5), ("learner", -240.0, 1.0, 1.0), ("learner", 40.0, 0.0, 0.75),
])
def test_learner_utility(winner, reward, w, u):
    assert learner_utility(lv(winner, reward), w) == pytest.approx(u, abs=1e-15)


# --------------------------------------------------------------------------------------
# expert update rules on hand-made histories


@pytest.mark.parametrize(("history", "expected"), [
    ("", 0.5), ("W", 0.6), ("WWW", 0.8), ("W" * 6, 1.0), ("W" * 9, 1.0),
    ("L", 0.4), ("L" * 7, 0.0), ("WLWW", 0.7), ("WWWWWWL", 0.9), ("LLLLLLWW", 0.2),
])
def test_paper_rule_win_loss(history, expected):
    s = PaperRule()
    for h in history:
        s.update(ev("expert" if h == "W" else "learner"))
    assert s.choose(np.random.default_rng(0)) == expected


def test_paper_rule_custom_bounds():
    s = PaperRule(start=0.3, step=0.25, lo=0.1, hi=0.6)
    got = []
    for h in "WWLLLW":
        s.update(ev("expert" if h == "W" else "learner"))
        got.append(s.sigma)
    assert got == [0.55, 0.6, 0.35, 0.1, 0.1, 0.35]


def test_paper_rule_reward_only():
    s = PaperRule()
    got = []
    for r in (100.0, 50.0, 200.0, 10.0, 90.0):
        s.update(ev(None, r))
        got.append(s.sigma)
    # first: no reference; 50 < 100 win; 200 >= 75 loss; 10 < 116.67 win; 90 >= 90 loss
    assert got == [0.5, 0.6, 0.5, 0.6, 0.5]
    assert s.reference == pytest.approx(90.0)


def test_paper_rule_reference_includes_full_information_rounds():
    s = PaperRule()
    s.update(ev("learner", 100.0))  # loss -> 0.4, reference 100
    s.update(ev(None, 99.0))  # 99 < 100: win -> 0.5
    assert s.sigma == 0.5


def test_exp3_sigma_hand_computed():
    s = Exp3Sigma(grid=(0.0, 0.5, 1.0), gamma=0.3)  # eta = 0.1
    np.testing.assert_allclose(s.probabilities(), [1 / 3] * 3, rtol=0, atol=1e-15)
    s.update(ev("expert", sigma=0.5))  # u = 1, p = 1/3: L1 = 0.1 * 3 = 0.3
    e = math.exp(0.3)
    p = [0.7 / (2 + e) + 0.1, 0.7 * e / (2 + e) + 0.1, 0.7 / (2 + e) + 0.1]
    np.testing.assert_allclose(s.probabilities(), p, rtol=0, atol=1e-14)
    np.testing.assert_allclose(s.probabilities(), [0.308964, 0.382072, 0.308964], atol=1e-6)
    s.update(ev("learner", sigma=0.0))  # u = 0: no change
    np.testing.assert_allclose(s.probabilities(), p, rtol=0, atol=1e-14)
    s.update(ev(None, -240.0, sigma=1.0))  # reward-only: u = 0.5
    l2 = 0.1 * 0.5 / p[2]
    w = np.array([1.0, e, math.exp(l2)])
    np.testing.assert_allclose(s.probabilities(), 0.7 * w / w.sum() + 0.1, rtol=0, atol=1e-14)
    assert s._core.log_w.tolist() == pytest.approx([0.0, 0.3, l2], abs=1e-15)


def test_exp3_explicit_eta():
    s = Exp3Sigma(grid=(0.2, 0.4), gamma=1.0, eta=5.0)
    s.update(ev("expert", sigma=0.4))
    # gamma = 1: always uniform play, but the weights still move by eta * u / p = 10
    np.testing.assert_allclose(s.probabilities(), [0.5, 0.5])
    assert s._core.log_w.tolist() == [0.0, 10.0]


def test_regret_matching_sigma_hand_computed():
    s = RegretMatchingSigma(grid=(0.0, 0.5, 1.0), explore=0.3)
    np.testing.assert_allclose(s.probabilities(), [1 / 3] * 3, atol=1e-15)
    s.update(ev("expert", sigma=0.5))  # u=1, q=1/3: R = [-1, 2, -1]
    np.testing.assert_allclose(s.regrets, [-1.0, 2.0, -1.0], atol=1e-14)
    np.testing.assert_allclose(s.probabilities(), [0.1, 0.8, 0.1], atol=1e-14)
    s.update(ev(None, -240.0, sigma=0.0))  # u=0.5, q=0.1: û0 = 5, R += [4.5, -0.5, -0.5]
    np.testing.assert_allclose(s.regrets, [3.5, 1.5, -1.5], atol=1e-13)
    np.testing.assert_allclose(s.probabilities(), [0.59, 0.31, 0.1], atol=1e-13)
    s.update(ev("learner", sigma=1.0))  # u = 0: no change
    np.testing.assert_allclose(s.regrets, [3.5, 1.5, -1.5], atol=1e-13)


def test_regret_matching_uniform_without_positive_regret():
    s = RegretMatchingSigma(grid=(0.1, 0.2), explore=0.0)
    s.update(ev("learner", sigma=0.1))
    np.testing.assert_allclose(s.probabilities(), [0.5, 0.5])


def test_pure_bandit_regret_matching_locks_onto_first_scoring_arm():
    s = RegretMatchingSigma(grid=(0.0, 0.5, 1.0), explore=0.0)
    s.update(ev("expert", sigma=1.0))  # R = [-1, 2, -1]
    np.testing.assert_allclose(s.probabilities(), [0.0, 0.0, 1.0])
    rng = np.random.default_rng(3)
    assert {s.choose(rng) for _ in range(200)} == {1.0}  # never an arm of probability 0
    with pytest.raises(ValueError, match="probability 0"):
        s.update(ev("expert", sigma=0.0))


class _EdgeRng:
    """Stands in for a Generator whose draw lands on the very top of [0, 1)."""

    def random(self):
        return 1.0


def test_sampling_never_returns_a_zero_probability_arm_at_the_edge():
    s = RegretMatchingSigma(grid=(0.0, 0.5, 1.0), explore=0.0)
    s.update(ev("expert", sigma=0.0))  # locks onto arm 0: p = [1, 0, 0]
    assert s.choose(_EdgeRng()) == 0.0
    t = RegretMatchingThresholds(grid=((0.5, 0.5), (1.0, 1.0)), explore=0.0, win_weight=1.0)
    t.update(lv("learner", scales=(0.5, 0.5)))
    assert t.choose(_EdgeRng()) == (0.5, 0.5)


@pytest.mark.parametrize("factory", [lambda: FixedSigma(0.36), RandomSigma])
def test_oblivious_experts_ignore_outcomes(factory):
    a, b = factory(), factory()
    for r in range(5):
        a.update(ev("expert", 300.0 - r, rnd=r))
    assert a.config() == b.config()
    assert run_expert(a, np.random.default_rng(1), 20) == run_expert(b, np.random.default_rng(1), 20)


def test_random_sigma_is_uniform():
    s = RandomSigma()
    rng = np.random.default_rng(4)
    draws = [s.choose(rng) for _ in range(6000)]
    counts = [draws.count(g) for g in DEFAULT_SIGMA_GRID]
    assert all(850 < c < 1150 for c in counts), counts


def test_sampling_follows_the_probabilities():
    s = Exp3Sigma(grid=(0.0, 0.5, 1.0), gamma=0.1, eta=1.0)
    s.update(ev("expert", sigma=1.0))
    p = s.probabilities()
    rng = np.random.default_rng(5)
    draws = np.array([s.choose(rng) for _ in range(8000)])
    freq = np.array([(draws == g).mean() for g in s.grid])
    np.testing.assert_allclose(freq, p, atol=0.02)


# --------------------------------------------------------------------------------------
# learner update rules on hand-made histories


@pytest.mark.parametrize(("history", "expected"), [
    ("", 1.0), ("L", 0.8), ("LL", 0.64), ("W", 1.25), ("WW", 1.5625), ("L" * 7, 0.25),
    ("W" * 7, 4.0), ("LW", 1.0), ("WWL", 1.25), ("L" * 10 + "W", 0.3125),
])
def test_paper_rule_thresholds(history, expected):
    s = PaperRuleThresholds(hi=4.0)
    for h in history:
        s.update(lv("learner" if h == "W" else "expert"))
    assert s.choose(np.random.default_rng(0)) == (expected, expected)


@pytest.mark.parametrize(("history", "expected"), [("W", 1.25), ("WWW", 1.25), ("WWL", 1.0)])
def test_paper_rule_default_allows_one_step_above_the_clean_defaults(history, expected):
    s = PaperRuleThresholds()
    for h in history:
        s.update(lv("learner" if h == "W" else "expert"))
    assert s.choose(np.random.default_rng(0)) == (expected, expected)


def test_paper_rule_thresholds_pair_start():
    s = PaperRuleThresholds(start=(0.5, 2.0), factor=0.5, lo=0.3, hi=3.0)
    s.update(lv("expert"))
    assert (s.o_scale, s.f_scale) == (0.3, 1.0)
    s.update(lv("learner"))
    s.update(lv("learner"))
    assert (s.o_scale, s.f_scale) == (1.2, 3.0)


def test_hedge_thresholds_hand_computed():
    s = HedgeThresholds(grid=((0.5, 0.5), (1.0, 1.0)), gamma=0.2, eta=0.5)
    np.testing.assert_allclose(s.probabilities(), [0.5, 0.5])
    s.update(lv("learner", 320.0, (1.0, 1.0)))  # u = 1, p = 0.5: L1 = 1
    e = math.e
    p = [0.8 / (1 + e) + 0.1, 0.8 * e / (1 + e) + 0.1]
    np.testing.assert_allclose(s.probabilities(), p, rtol=0, atol=1e-14)
    s.update(lv("expert", -240.0, (0.5, 0.5)))  # u = 0.5 * 0 + 0.5 * 0.5 = 0.25
    l0 = 0.5 * 0.25 / p[0]
    w = np.array([math.exp(l0), e])
    np.testing.assert_allclose(s.probabilities(), 0.8 * w / w.sum() + 0.1, rtol=0, atol=1e-14)


def test_hedge_default_eta_is_gamma_over_k():
    s = HedgeThresholds(gamma=0.25)  # K = 5: eta = 0.05
    s.update(lv("learner", 320.0, (2.0, 2.0)))  # u = 1, p = 0.2
    assert s._core.log_w.tolist() == pytest.approx([0, 0, 0, 0, 0.25], abs=1e-15)


def test_regret_matching_thresholds_hand_computed():
    s = RegretMatchingThresholds(grid=((0.5, 0.5), (1.0, 1.0)), explore=0.2, win_weight=1.0)
    s.update(lv("learner", scales=(0.5, 0.5)))  # u=1, q=0.5: R = [1, -1]
    np.testing.assert_allclose(s.regrets, [1.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(s.probabilities(), [0.9, 0.1], atol=1e-15)
    s.update(lv("learner", scales=(1.0, 1.0)))  # u=1, q=0.1: û1 = 10, R += [-1, 9]
    np.testing.assert_allclose(s.regrets, [0.0, 8.0], atol=1e-13)
    np.testing.assert_allclose(s.probabilities(), [0.1, 0.9], atol=1e-13)
    s.update(lv("expert", scales=(1.0, 1.0)))  # u = 0
    np.testing.assert_allclose(s.regrets, [0.0, 8.0], atol=1e-13)


@pytest.mark.parametrize("factory", [NoDefence, lambda: FixedThresholds(0.5, 2.0)])
def test_oblivious_learners_ignore_outcomes(factory):
    s = factory()
    before = s.choose(np.random.default_rng(0))
    for r in range(4):
        s.update(lv("expert", -500.0, before, rnd=r))
    assert s.choose(np.random.default_rng(1)) == before


def test_no_defence_accepts_everything():
    assert NoDefence().choose(np.random.default_rng(0)) == (math.inf, math.inf) == ACCEPT_ALL


def test_default_grids():
    assert DEFAULT_SIGMA_GRID == (0.0, 0.09, 0.27, 0.36, 0.54, 0.81)
    assert DEFAULT_THRESHOLD_GRID == ((0.5, 0.5), (0.75, 0.75), (1.0, 1.0), (1.5, 1.5), (2.0, 2.0))
    assert Exp3Sigma().grid == DEFAULT_SIGMA_GRID
    assert HedgeThresholds().grid == DEFAULT_THRESHOLD_GRID
    assert RegretMatchingThresholds().grid == DEFAULT_THRESHOLD_GRID


# --------------------------------------------------------------------------------------
# off-grid and wrong-type updates


@pytest.mark.parametrize("factory", [Exp3Sigma, RegretMatchingSigma])
def test_expert_update_off_grid(factory):
    with pytest.raises(ValueError, match="not an arm"):
        factory().update(ev("expert", sigma=0.5))


@pytest.mark.parametrize("factory", [HedgeThresholds, RegretMatchingThresholds])
def test_learner_update_off_grid(factory):
    with pytest.raises(ValueError, match="not an arm"):
        factory().update(lv("expert", scales=(0.5, 1.0)))


@pytest.mark.parametrize("name", sorted(EXPERT_FACTORIES))
def test_expert_update_wrong_view_type(name):
    with pytest.raises(TypeError):
        EXPERT_FACTORIES[name]().update(lv("expert"))


@pytest.mark.parametrize("name", sorted(LEARNER_FACTORIES))
def test_learner_update_wrong_view_type(name):
    with pytest.raises(TypeError):
        LEARNER_FACTORIES[name]().update(ev("expert"))


# --------------------------------------------------------------------------------------
# determinism and rebuilding from the config


@pytest.mark.parametrize("reward_only", [False, True])
@pytest.mark.parametrize("name", sorted(EXPERT_FACTORIES))
def test_expert_determinism(name, reward_only):
    f = EXPERT_FACTORIES[name]
    a = run_expert(f(), np.random.default_rng(11), 40, reward_only=reward_only)
    b = run_expert(f(), np.random.default_rng(11), 40, reward_only=reward_only)
    assert a == b
    assert all(type(x) is float for x in a)


@pytest.mark.parametrize("name", sorted(LEARNER_FACTORIES))
def test_learner_determinism(name):
    f = LEARNER_FACTORIES[name]
    a = run_learner(f(), np.random.default_rng(12), 40)
    b = run_learner(f(), np.random.default_rng(12), 40)
    assert a == b
    assert all(type(x) is tuple and len(x) == 2 and all(type(v) is float for v in x) for x in a)


def test_adaptive_strategies_do_depend_on_the_seed():
    a = run_expert(Exp3Sigma(), np.random.default_rng(1), 30)
    b = run_expert(Exp3Sigma(), np.random.default_rng(2), 30)
    assert a != b


def _json(d):
    return json.loads(json.dumps(d, allow_nan=False))


@pytest.mark.parametrize("reward_only", [False, True])
@pytest.mark.parametrize("name", sorted(EXPERT_FACTORIES))
def test_expert_rebuilt_from_config_replays_to_the_same_future(name, reward_only):
    """A resumed match rebuilds each strategy from its JSON ``config()`` and replays the
    recorded rounds with the same generator: the choices after the replay are the same."""
    s = EXPERT_FACTORIES[name]()
    rng = np.random.default_rng(21)
    past = run_expert(s, rng, 17, reward_only=reward_only)
    future = run_expert(s, rng, 25, start=17, reward_only=reward_only)

    t = make_expert_strategy(s.name, **_json(s.config()))
    rng = np.random.default_rng(21)
    assert run_expert(t, rng, 17, reward_only=reward_only) == past
    assert run_expert(t, rng, 25, start=17, reward_only=reward_only) == future


@pytest.mark.parametrize("name", sorted(LEARNER_FACTORIES))
def test_learner_rebuilt_from_config_replays_to_the_same_future(name):
    s = LEARNER_FACTORIES[name]()
    rng = np.random.default_rng(22)
    past = run_learner(s, rng, 17)
    future = run_learner(s, rng, 25, start=17)

    t = make_learner_strategy(s.name, **_json(s.config()))
    rng = np.random.default_rng(22)
    assert run_learner(t, rng, 17) == past
    assert run_learner(t, rng, 25, start=17) == future


def test_infinite_scales_serialise_as_strict_json():
    s = HedgeThresholds(grid=((math.inf, math.inf), (1.0, 1.0)))
    d = _json(s.config())
    assert d["grid"][0] == ["inf", "inf"]
    assert make_learner_strategy("hedge", **d).grid == s.grid
    assert make_learner_strategy("fixed", o_scale="inf").o_scale == math.inf


# --------------------------------------------------------------------------------------
# bounds (hypothesis)

outcomes = st.lists(
    st.tuples(st.sampled_from(["expert", "learner", None]),
              st.floats(-2000.0, 1000.0, allow_nan=False)),
    min_size=1, max_size=30,
)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(EXPERT_FACTORIES)), history=outcomes,
       seed=st.integers(0, 2**32 - 1))
def test_expert_choices_stay_in_bounds(name, history, seed):
    s = EXPERT_FACTORIES[name]()
    ok = expert_bounds(s)
    rng = np.random.default_rng(seed)
    for r, (winner, reward) in enumerate(history):
        x = s.choose(rng)
        assert 0.0 <= x <= 1.0 and ok(x), x
        if hasattr(s, "probabilities"):
            p = s.probabilities()
            assert np.all(p >= 0) and p.sum() == pytest.approx(1.0)
        s.update(ExpertView(r, x, winner, reward))


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(LEARNER_FACTORIES)),
       history=st.lists(st.tuples(st.sampled_from(["expert", "learner"]),
                                  st.floats(-2000.0, 1000.0, allow_nan=False),
                                  st.floats(0.0, 1.0)), min_size=1, max_size=30),
       seed=st.integers(0, 2**32 - 1))
def test_learner_choices_stay_in_bounds(name, history, seed):
    s = LEARNER_FACTORIES[name]()
    ok = learner_bounds(s)
    rng = np.random.default_rng(seed)
    for r, (winner, reward, acc) in enumerate(history):
        x = s.choose(rng)
        assert all(v > 0 for v in x) and ok(x), x
        s.update(LearnerView(r, x[0], x[1], winner, reward, acc))


@settings(max_examples=60, deadline=None)
@given(lo=st.floats(0.0, 1.0), width=st.floats(0.0, 1.0), frac=st.floats(0.0, 1.0),
       step=st.floats(1e-6, 1.0), history=outcomes)
def test_paper_rule_any_parameters_stays_in_bounds(lo, width, frac, step, history):
    hi = min(1.0, lo + width)
    start = min(hi, max(lo, lo + frac * (hi - lo)))
    s = PaperRule(start=start, step=step, lo=lo, hi=hi)
    for r, (winner, reward) in enumerate(history):
        x = s.choose(np.random.default_rng(0))
        assert lo - 1e-12 <= x <= hi + 1e-12
        s.update(ExpertView(r, x, winner, reward))


@settings(max_examples=60, deadline=None)
@given(lo=st.floats(0.01, 5.0), ratio=st.floats(1.0, 10.0), factor=st.floats(0.01, 0.99),
       wins=st.lists(st.booleans(), max_size=30))
def test_paper_rule_thresholds_any_parameters_stays_in_bounds(lo, ratio, factor, wins):
    hi = lo * ratio
    s = PaperRuleThresholds(start=hi, factor=factor, lo=lo, hi=hi)
    for w in wins:
        s.update(lv("learner" if w else "expert"))
        assert lo - 1e-9 <= s.o_scale <= hi + 1e-9 and s.o_scale == s.f_scale


# --------------------------------------------------------------------------------------
# registries and parameter validation


def test_registries():
    assert set(EXPERT_STRATEGIES) == {"fixed", "paper", "random", "exp3", "regret", "best"}
    assert set(LEARNER_STRATEGIES) == {"no-defence", "fixed", "paper", "hedge", "regret"}
    assert isinstance(make_expert_strategy("fixed", sigma=0.54), FixedSigma)
    assert isinstance(make_expert_strategy("exp3", gamma=0.2), Exp3Sigma)
    assert isinstance(make_learner_strategy("no-defence"), NoDefence)
    assert isinstance(make_learner_strategy("hedge", eta=0.3), HedgeThresholds)
    for name, ctor in EXPERT_STRATEGIES.items():
        kw = {"sigma": 0.1} if name == "fixed" else {}
        s = ctor(**kw)
        assert s.name == name
        t = make_expert_strategy(name, **s.config())
        assert type(t) is type(s) and t.config() == s.config()
    for name, ctor in LEARNER_STRATEGIES.items():
        s = ctor()
        assert s.name == name
        t = make_learner_strategy(name, **s.config())
        assert type(t) is type(s) and t.config() == s.config()


def test_unknown_expert_strategy():
    with pytest.raises(ValueError, match=r"unknown expert strategy 'nope'; choose from .*exp3"):
        make_expert_strategy("nope")


def test_unknown_learner_strategy():
    with pytest.raises(ValueError, match=r"unknown learner strategy 'hedgehog'; choose from .*no-defence"):
        make_learner_strategy("hedgehog")


@pytest.mark.parametrize(("maker", "name", "kw"), [
    (make_expert_strategy, "fixed", {}),
    (make_expert_strategy, "paper", {"speed": 2}),
    (make_learner_strategy, "no-defence", {"o_scale": 1.0}),
])
def test_bad_strategy_arguments(maker, name, kw):
    with pytest.raises(ValueError, match="bad arguments"):
        maker(name, **kw)


@pytest.mark.parametrize("build", [
    lambda: FixedSigma(1.5), lambda: FixedSigma(-0.01), lambda: FixedSigma(math.nan),
    lambda: FixedSigma("x"),
    lambda: PaperRule(start=0.9, hi=0.8), lambda: PaperRule(lo=0.6, hi=0.4),
    lambda: PaperRule(step=0.0), lambda: PaperRule(step=-0.1), lambda: PaperRule(step=math.nan),
    lambda: PaperRule(hi=1.2), lambda: PaperRule(start=math.nan),
    lambda: RandomSigma(()), lambda: RandomSigma((0.1, 1.1)), lambda: RandomSigma((0.2, 0.2)),
    lambda: RandomSigma((math.nan,)), lambda: RandomSigma(0.5),
    lambda: Exp3Sigma(gamma=0.0), lambda: Exp3Sigma(gamma=1.5), lambda: Exp3Sigma(gamma=math.nan),
    lambda: Exp3Sigma(eta=0.0), lambda: Exp3Sigma(eta=-1.0), lambda: Exp3Sigma(eta=math.nan),
    lambda: Exp3Sigma(eta=math.inf), lambda: Exp3Sigma(grid=[]),
    lambda: RegretMatchingSigma(grid=[]), lambda: RegretMatchingSigma(explore=-0.1),
    lambda: RegretMatchingSigma(explore=1.1),
])
def test_expert_parameter_validation(build):
    with pytest.raises(ValueError):
        build()


@pytest.mark.parametrize("build", [
    lambda: FixedThresholds(0.0, 1.0), lambda: FixedThresholds(1.0, -1.0),
    lambda: FixedThresholds(math.nan, 1.0), lambda: FixedThresholds("big", 1.0),
    lambda: PaperRuleThresholds(factor=1.0), lambda: PaperRuleThresholds(factor=0.0),
    lambda: PaperRuleThresholds(factor=1.25), lambda: PaperRuleThresholds(lo=2.0, hi=1.0),
    lambda: PaperRuleThresholds(start=5.0), lambda: PaperRuleThresholds(lo=0.0),
    lambda: PaperRuleThresholds(hi=math.inf), lambda: PaperRuleThresholds(start=(1.0, 2.0, 3.0)),
    lambda: HedgeThresholds(grid=[]), lambda: HedgeThresholds(grid=[(1.0,)]),
    lambda: HedgeThresholds(grid=[(1.0, 0.0)]), lambda: HedgeThresholds(grid=[(1.0, math.nan)]),
    lambda: HedgeThresholds(grid=[(1.0, 1.0), (1.0, 1.0)]), lambda: HedgeThresholds(grid=[1.0]),
    lambda: HedgeThresholds(gamma=0.0), lambda: HedgeThresholds(eta=-0.5),
    lambda: HedgeThresholds(win_weight=1.5), lambda: HedgeThresholds(win_weight=math.nan),
    lambda: RegretMatchingThresholds(grid=[]), lambda: RegretMatchingThresholds(explore=2.0),
    lambda: RegretMatchingThresholds(win_weight=-0.1),
])
def test_learner_parameter_validation(build):
    with pytest.raises(ValueError):
        build()


def test_validation_messages_are_one_line():
    for build in (lambda: FixedSigma(2.0), lambda: Exp3Sigma(gamma=0), lambda: RandomSigma([]),
                  lambda: FixedThresholds(-1.0), lambda: HedgeThresholds(grid=[(1, 2, 3)])):
        with pytest.raises(ValueError) as info:
            build()
        assert "\n" not in str(info.value) and str(info.value)


# --------------------------------------------------------------------------------------
# meta-game solver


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
@given(st.integers(1, 6).flatmap(lambda m: st.integers(1, 6).flatmap(
    lambda n: st.lists(st.lists(st.integers(-10, 10), min_size=n, max_size=n),
                       min_size=m, max_size=m))))
def test_solver_on_degenerate_integer_games(rows):
    a = np.array(rows, dtype=float)
    res = solve_zero_sum(a)
    assert res.value == pytest.approx(_nashpy_value(a), abs=1e-6)
    assert exploitability(a, res.row_strategy, res.col_strategy).total < 1e-6


def test_solver_on_lunar_lander_scale_payoffs():
    # learner mean rewards (rows: learners, cols: sigma), roughly Table 1 magnitudes
    a = np.array([[255.4, 249.3, 223.2, 12.6, -223.1, -492.7],
                  [240.0, 238.0, 230.0, 150.0, 20.0, -100.0],
                  [200.0, 199.0, 198.0, 190.0, 150.0, 80.0]])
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


@pytest.mark.parametrize("payoff", [
    np.array([[1.0, math.nan]]), np.array([[math.inf, 0.0]]), np.zeros((0, 3)),
    np.zeros(3), np.zeros((2, 2, 2)), [["a", "b"]],
])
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


@pytest.mark.parametrize(("row", "col"), [
    ([1.0], [0.5, 0.5]), ([0.5, 0.5], [0.5, 0.5, 0.0]), ([1.5, -0.5], [0.5, 0.5]),
    ([0.4, 0.4], [0.5, 0.5]), ([math.nan, 1.0], [0.5, 0.5]),
])
def test_exploitability_rejects(row, col):
    with pytest.raises(ValueError):
        exploitability(np.eye(2), row, col)
