"""The learner's strategies (components.strategies.learner)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.strategies import (
    ACCEPT_ALL,
    DEFAULT_THRESHOLD_GRID,
    AcceptAll,
    FixedThresholds,
    HedgeThresholds,
    LearnerView,
    PaperRuleThresholds,
    RegretMatchingThresholds,
    make_learner_strategy,
)
from tests.components.strategies.helpers import (
    LEARNER_FACTORIES,
    ev,
    learner_bounds,
    lv,
    run_learner,
    strict_json,
)


@pytest.mark.parametrize(
    ("history", "expected"),
    [
        ("", 1.0),
        ("L", 0.8),
        ("LL", 0.64),
        ("W", 1.25),
        ("WW", 1.5625),
        ("L" * 7, 0.25),
        ("W" * 7, 4.0),
        ("LW", 1.0),
        ("WWL", 1.25),
        ("L" * 10 + "W", 0.3125),
    ],
)
def test_paper_rule_thresholds(history, expected):
    s = PaperRuleThresholds(hi=4.0)
    for h in history:
        s.update(lv("learner" if h == "W" else "expert"))
    assert s.choose(np.random.default_rng(0)) == (expected, expected)


@pytest.mark.parametrize(
    ("history", "expected"), [("W", 1.0), ("WWW", 1.0), ("WWL", 0.8), ("LW", 1.0), ("LLW", 0.8)]
)
def test_paper_rule_default_never_loosens_past_the_clean_defaults(history, expected):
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


@pytest.mark.parametrize("factory", [AcceptAll, lambda: FixedThresholds(0.5, 2.0)])
def test_oblivious_learners_ignore_outcomes(factory):
    s = factory()
    before = s.choose(np.random.default_rng(0))
    for r in range(4):
        s.update(lv("expert", -500.0, before, rnd=r))
    assert s.choose(np.random.default_rng(1)) == before


def test_accept_all_accepts_everything():
    assert AcceptAll().choose(np.random.default_rng(0)) == (math.inf, math.inf) == ACCEPT_ALL


def test_default_threshold_grid():
    assert DEFAULT_THRESHOLD_GRID == ((0.5, 0.5), (0.75, 0.75), (1.0, 1.0), (1.5, 1.5), (2.0, 2.0))
    assert HedgeThresholds().grid == DEFAULT_THRESHOLD_GRID
    assert RegretMatchingThresholds().grid == DEFAULT_THRESHOLD_GRID


@pytest.mark.parametrize("factory", [HedgeThresholds, RegretMatchingThresholds])
def test_learner_update_off_grid(factory):
    with pytest.raises(ValueError, match="not an arm"):
        factory().update(lv("expert", scales=(0.5, 1.0)))


@pytest.mark.parametrize("name", sorted(LEARNER_FACTORIES))
def test_learner_update_wrong_view_type(name):
    with pytest.raises(TypeError):
        LEARNER_FACTORIES[name]().update(ev("expert"))


@pytest.mark.parametrize("name", sorted(LEARNER_FACTORIES))
def test_learner_determinism(name):
    f = LEARNER_FACTORIES[name]
    a = run_learner(f(), np.random.default_rng(12), 40)
    b = run_learner(f(), np.random.default_rng(12), 40)
    assert a == b
    assert all(type(x) is tuple and len(x) == 2 and all(type(v) is float for v in x) for x in a)


@pytest.mark.parametrize("name", sorted(LEARNER_FACTORIES))
def test_learner_rebuilt_from_config_replays_to_the_same_future(name):
    s = LEARNER_FACTORIES[name]()
    rng = np.random.default_rng(22)
    past = run_learner(s, rng, 17)
    future = run_learner(s, rng, 25, start=17)

    t = make_learner_strategy(s.name, **strict_json(s.config()))
    rng = np.random.default_rng(22)
    assert run_learner(t, rng, 17) == past
    assert run_learner(t, rng, 25, start=17) == future


def test_infinite_scales_serialise_as_strict_json():
    s = HedgeThresholds(grid=((math.inf, math.inf), (1.0, 1.0)))
    d = strict_json(s.config())
    assert d["grid"][0] == ["inf", "inf"]
    assert make_learner_strategy("hedge", **d).grid == s.grid
    assert make_learner_strategy("fixed", o_scale="inf").o_scale == math.inf


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(sorted(LEARNER_FACTORIES)),
    history=st.lists(
        st.tuples(
            st.sampled_from(["expert", "learner"]),
            st.floats(-2000.0, 1000.0, allow_nan=False),
            st.floats(0.0, 1.0),
        ),
        min_size=1,
        max_size=30,
    ),
    seed=st.integers(0, 2**32 - 1),
)
def test_learner_choices_stay_in_bounds(name, history, seed):
    s = LEARNER_FACTORIES[name]()
    ok = learner_bounds(s)
    rng = np.random.default_rng(seed)
    for r, (winner, reward, acc) in enumerate(history):
        x = s.choose(rng)
        assert all(v > 0 for v in x) and ok(x), x
        s.update(LearnerView(r, x[0], x[1], winner, reward, acc))


@settings(max_examples=60, deadline=None)
@given(
    lo=st.floats(0.01, 5.0),
    ratio=st.floats(1.0, 10.0),
    factor=st.floats(0.01, 0.99),
    wins=st.lists(st.booleans(), max_size=30),
)
def test_paper_rule_thresholds_any_parameters_stays_in_bounds(lo, ratio, factor, wins):
    hi = lo * ratio
    s = PaperRuleThresholds(start=hi, factor=factor, lo=lo, hi=hi)
    for w in wins:
        s.update(lv("learner" if w else "expert"))
        assert lo - 1e-9 <= s.o_scale <= hi + 1e-9 and s.o_scale == s.f_scale


@pytest.mark.parametrize(
    "build",
    [
        lambda: FixedThresholds(0.0, 1.0),
        lambda: FixedThresholds(1.0, -1.0),
        lambda: FixedThresholds(math.nan, 1.0),
        lambda: FixedThresholds("big", 1.0),
        lambda: PaperRuleThresholds(factor=1.0),
        lambda: PaperRuleThresholds(factor=0.0),
        lambda: PaperRuleThresholds(factor=1.25),
        lambda: PaperRuleThresholds(lo=2.0, hi=1.0),
        lambda: PaperRuleThresholds(start=5.0),
        lambda: PaperRuleThresholds(lo=0.0),
        lambda: PaperRuleThresholds(hi=math.inf),
        lambda: PaperRuleThresholds(start=(1.0, 2.0, 3.0)),
        lambda: HedgeThresholds(grid=[]),
        lambda: HedgeThresholds(grid=[(1.0,)]),
        lambda: HedgeThresholds(grid=[(1.0, 0.0)]),
        lambda: HedgeThresholds(grid=[(1.0, math.nan)]),
        lambda: HedgeThresholds(grid=[(1.0, 1.0), (1.0, 1.0)]),
        lambda: HedgeThresholds(grid=[1.0]),
        lambda: HedgeThresholds(gamma=0.0),
        lambda: HedgeThresholds(eta=-0.5),
        lambda: HedgeThresholds(win_weight=1.5),
        lambda: HedgeThresholds(win_weight=math.nan),
        lambda: RegretMatchingThresholds(grid=[]),
        lambda: RegretMatchingThresholds(explore=2.0),
        lambda: RegretMatchingThresholds(win_weight=-0.1),
    ],
)
def test_learner_parameter_validation(build):
    with pytest.raises(ValueError):
        build()


def _checked(agreement, base=0.99, scales=(1.0, 1.0), winner="expert"):
    """A view whose referee bit says ``winner`` (which the self-check must ignore)."""
    from components.strategies import LearnerView

    return LearnerView(
        0, *scales, winner, 100.0, 0.5, trusted_agreement=agreement, trusted_base=base
    )


def test_the_self_check_moves_on_its_own_check_never_on_the_referee():
    from components.strategies import SelfCheckThresholds

    s = SelfCheckThresholds(start=1.0, factor=0.5, lo=0.25, hi=1.0, tolerance=0.05)
    # the referee says the learner lost, but its policy still agrees with T_C: a win
    s.update(_checked(0.95, winner="expert"))
    assert (s.o_scale, s.f_scale) == (1.0, 1.0)  # already at hi
    # agreement more than the tolerance below T_C's own: a loss, though the referee says won
    s.update(_checked(0.93, winner="learner"))
    assert (s.o_scale, s.f_scale) == (0.5, 0.5)
    s.update(_checked(0.5))
    s.update(_checked(0.5))
    assert s.o_scale == 0.25  # clipped at lo
    s.update(_checked(0.99))
    assert s.o_scale == 0.5  # looser after a win
    assert s.config()["tolerance"] == 0.05
    assert SelfCheckThresholds(**s.config()).config() == s.config()


def test_the_self_check_needs_its_check_and_bounds_its_tolerance():
    from components.strategies import LearnerView, SelfCheckThresholds

    with pytest.raises(ValueError, match="own check"):
        SelfCheckThresholds().update(LearnerView(0, 1.0, 1.0, "learner", 0.0, 0.5))
    with pytest.raises(ValueError, match="tolerance"):
        SelfCheckThresholds(tolerance=1.5)
    with pytest.raises(ValueError, match="trusted_agreement"):
        _checked(1.5)
