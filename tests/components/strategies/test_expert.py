"""The expert's strategies (components.strategies.expert), best response included."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.strategies import (
    DEFAULT_SIGMA_GRID,
    BestResponse,
    Exp3Sigma,
    ExpertView,
    FixedSigma,
    PaperRule,
    RandomSigma,
    RegretMatchingSigma,
    make_expert_strategy,
)
from tests.components.strategies.helpers import (
    EXPERT_FACTORIES,
    ev,
    expert_bounds,
    lv,
    run_expert,
    strict_json,
)


@pytest.mark.parametrize(
    ("history", "expected"),
    [
        ("", 0.5),
        ("W", 0.6),
        ("WWW", 0.8),
        ("W" * 6, 1.0),
        ("W" * 9, 1.0),
        ("L", 0.4),
        ("L" * 7, 0.0),
        ("WLWW", 0.7),
        ("WWWWWWL", 0.9),
        ("LLLLLLWW", 0.2),
    ],
)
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


@pytest.mark.parametrize("factory", [lambda: FixedSigma(0.36), RandomSigma])
def test_oblivious_experts_ignore_outcomes(factory):
    a, b = factory(), factory()
    for r in range(5):
        a.update(ev("expert", 300.0 - r, rnd=r))
    assert a.config() == b.config()
    assert run_expert(a, np.random.default_rng(1), 20) == run_expert(
        b, np.random.default_rng(1), 20
    )


def test_random_sigma_is_uniform():
    s = RandomSigma()
    rng = np.random.default_rng(4)
    draws = [s.choose(rng) for _ in range(6000)]
    counts = [draws.count(g) for g in DEFAULT_SIGMA_GRID]
    assert all(850 < c < 1150 for c in counts), counts


def test_default_sigma_grid():
    assert DEFAULT_SIGMA_GRID == (0.0, 0.09, 0.27, 0.36, 0.54, 0.81)
    assert Exp3Sigma().grid == DEFAULT_SIGMA_GRID


@pytest.mark.parametrize("factory", [Exp3Sigma, RegretMatchingSigma])
def test_expert_update_off_grid(factory):
    with pytest.raises(ValueError, match="not an arm"):
        factory().update(ev("expert", sigma=0.5))


@pytest.mark.parametrize("name", sorted(EXPERT_FACTORIES))
def test_expert_update_wrong_view_type(name):
    with pytest.raises(TypeError):
        EXPERT_FACTORIES[name]().update(lv("expert"))


@pytest.mark.parametrize("reward_only", [False, True])
@pytest.mark.parametrize("name", sorted(EXPERT_FACTORIES))
def test_expert_determinism(name, reward_only):
    f = EXPERT_FACTORIES[name]
    a = run_expert(f(), np.random.default_rng(11), 40, reward_only=reward_only)
    b = run_expert(f(), np.random.default_rng(11), 40, reward_only=reward_only)
    assert a == b
    assert all(type(x) is float for x in a)


def test_adaptive_strategies_do_depend_on_the_seed():
    a = run_expert(Exp3Sigma(), np.random.default_rng(1), 30)
    b = run_expert(Exp3Sigma(), np.random.default_rng(2), 30)
    assert a != b


@pytest.mark.parametrize("reward_only", [False, True])
@pytest.mark.parametrize("name", sorted(EXPERT_FACTORIES))
def test_expert_rebuilt_from_config_replays_to_the_same_future(name, reward_only):
    """A resumed match rebuilds each strategy from its JSON ``config()`` and replays the
    recorded rounds with the same generator: the choices after the replay are the same."""
    s = EXPERT_FACTORIES[name]()
    rng = np.random.default_rng(21)
    past = run_expert(s, rng, 17, reward_only=reward_only)
    future = run_expert(s, rng, 25, start=17, reward_only=reward_only)

    t = make_expert_strategy(s.name, **strict_json(s.config()))
    rng = np.random.default_rng(21)
    assert run_expert(t, rng, 17, reward_only=reward_only) == past
    assert run_expert(t, rng, 25, start=17, reward_only=reward_only) == future


outcomes = st.lists(
    st.tuples(
        st.sampled_from(["expert", "learner", None]), st.floats(-2000.0, 1000.0, allow_nan=False)
    ),
    min_size=1,
    max_size=30,
)


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(sorted(EXPERT_FACTORIES)), history=outcomes, seed=st.integers(0, 2**32 - 1)
)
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
@given(
    lo=st.floats(0.0, 1.0),
    width=st.floats(0.0, 1.0),
    frac=st.floats(0.0, 1.0),
    step=st.floats(1e-6, 1.0),
    history=outcomes,
)
def test_paper_rule_any_parameters_stays_in_bounds(lo, width, frac, step, history):
    hi = min(1.0, lo + width)
    start = min(hi, max(lo, lo + frac * (hi - lo)))
    s = PaperRule(start=start, step=step, lo=lo, hi=hi)
    for r, (winner, reward) in enumerate(history):
        x = s.choose(np.random.default_rng(0))
        assert lo - 1e-12 <= x <= hi + 1e-12
        s.update(ExpertView(r, x, winner, reward))


@pytest.mark.parametrize(
    "build",
    [
        lambda: FixedSigma(1.5),
        lambda: FixedSigma(-0.01),
        lambda: FixedSigma(math.nan),
        lambda: FixedSigma("x"),
        lambda: PaperRule(start=0.9, hi=0.8),
        lambda: PaperRule(lo=0.6, hi=0.4),
        lambda: PaperRule(step=0.0),
        lambda: PaperRule(step=-0.1),
        lambda: PaperRule(step=math.nan),
        lambda: PaperRule(hi=1.2),
        lambda: PaperRule(start=math.nan),
        lambda: RandomSigma(()),
        lambda: RandomSigma((0.1, 1.1)),
        lambda: RandomSigma((0.2, 0.2)),
        lambda: RandomSigma((math.nan,)),
        lambda: RandomSigma(0.5),
        lambda: Exp3Sigma(gamma=0.0),
        lambda: Exp3Sigma(gamma=1.5),
        lambda: Exp3Sigma(gamma=math.nan),
        lambda: Exp3Sigma(eta=0.0),
        lambda: Exp3Sigma(eta=-1.0),
        lambda: Exp3Sigma(eta=math.nan),
        lambda: Exp3Sigma(eta=math.inf),
        lambda: Exp3Sigma(grid=[]),
        lambda: RegretMatchingSigma(grid=[]),
        lambda: RegretMatchingSigma(explore=-0.1),
        lambda: RegretMatchingSigma(explore=1.1),
    ],
)
def test_expert_parameter_validation(build):
    with pytest.raises(ValueError):
        build()


def _play(strategy, payoff, rounds, seed=0):
    rng = np.random.default_rng(seed)
    for r in range(rounds):
        sigma, attack = strategy.move(rng)
        strategy.update(
            ExpertView(
                round=r,
                sigma=sigma,
                winner="learner",
                learner_reward=payoff[(sigma, attack)],
                attack=attack,
            )
        )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_best_response_finds_the_damaging_arm(seed):
    """On a toy game where one (sigma, attack) arm costs the learner 300 reward and every
    other arm nothing, the expert ends up playing that arm most of the time."""
    s = BestResponse(grid=(0.27, 0.54, 0.81), attacks=("a", "b"))
    payoff = {arm: 200.0 for arm in s.arms}
    damaging = (0.54, "b")
    payoff[damaging] = -100.0
    _play(s, payoff, 40, seed)
    p = s.probabilities()
    assert s.arms[int(np.argmax(p))] == damaging
    assert p.max() > 0.5


def test_best_response_ignores_the_winner():
    """It minimises the learner's reward: the referee's verdict does not change its moves."""
    a, b = BestResponse(), BestResponse()
    rng = np.random.default_rng(0)
    for r, reward in enumerate([10.0, 150.0, -30.0, 220.0]):
        sigma, _attack = a.move(rng)
        a.update(ExpertView(round=r, sigma=sigma, winner="expert", learner_reward=reward))
        b.update(ExpertView(round=r, sigma=sigma, winner=None, learner_reward=reward))
    assert np.array_equal(a.probabilities(), b.probabilities())


def test_best_response_without_attacks_names_none():
    s = BestResponse(grid=(0.5,))
    sigma, attack = s.move(np.random.default_rng(0))
    assert (sigma, attack) == (0.5, None)
    with pytest.raises(ValueError, match="not an arm"):
        s.update(ExpertView(round=0, sigma=0.3, winner=None, learner_reward=0.0))


def test_best_response_rebuilt_from_config_replays_to_the_same_state():
    s = BestResponse(attacks=("a", "b"))
    payoff = {arm: float(k) for k, arm in enumerate(s.arms)}
    _play(s, payoff, 5)
    t = make_expert_strategy("best", **s.config())
    _play(t, payoff, 5)
    assert np.array_equal(t.probabilities(), s.probabilities())


def test_marginal_utility_credits_the_change_not_the_level():
    """A learner's reward that stays where the previous move left it is no evidence for the
    move just played: under the marginal utility that arm's probability does not move,
    under the level utility (below the mean so far) it gains."""
    views = [("a", 100.0), ("b", 0.0), ("a", 0.0)]
    weights = {}
    for utility in ("marginal", "level"):
        s = BestResponse(grid=(0.5,), attacks=("a", "b"), utility=utility)
        for r, (attack, reward) in enumerate(views):
            before = s.probabilities()
            s.update(
                ExpertView(round=r, sigma=0.5, winner=None, learner_reward=reward, attack=attack)
            )
            if r == 1:
                assert s.probabilities()[1] > before[1]  # the drop of 100 is credited to b
        weights[utility] = (before, s.probabilities())
    before, after = weights["marginal"]
    assert np.array_equal(before, after)
    before, after = weights["level"]
    assert after[0] > before[0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_marginal_best_response_against_a_learner_with_memory(seed):
    """Toy learner that keeps its data: each round its reward moves by the effect of the
    arm played (one arm costs 40, the others let it recover by 10). The expert learns to
    play the arm that keeps pushing the reward down."""
    s = BestResponse(grid=(0.54, 0.81), attacks=("a", "b"))
    damaging = (0.81, "a")
    rng = np.random.default_rng(seed)
    reward = 200.0
    for r in range(40):
        sigma, attack = s.move(rng)
        reward = max(-900.0, reward + (-40.0 if (sigma, attack) == damaging else 10.0))
        s.update(
            ExpertView(round=r, sigma=sigma, winner=None, learner_reward=reward, attack=attack)
        )
    p = s.probabilities()
    assert s.arms[int(np.argmax(p))] == damaging and p.max() > 0.5


def test_prior_starts_from_the_surrogate_rewards():
    """The prior is one credit per arm of its utility over the arms' mean: log-weights
    ``eta * (u - mean(u))``, played as ``(1 - gamma) * softmax + gamma / K``."""
    s = BestResponse(attacks=("a", "b"), gamma=0.2, eta=8.0)
    rewards = [200.0, 150.0, -400.0, 100.0]
    s.prior(rewards)
    u = np.array([(320.0 - r) / 1120.0 for r in rewards])
    w = np.exp(8.0 * (u - u.mean()))
    want = 0.8 * w / w.sum() + 0.2 / 4
    assert np.allclose(s.probabilities(), want)
    assert s.arms[int(np.argmax(s.probabilities()))] == (0.81, "a")  # the -400 arm
    even = BestResponse(attacks=("a", "b"))
    even.prior([50.0] * 4)
    assert np.allclose(even.probabilities(), 0.25)


@pytest.mark.parametrize(
    ("rewards", "needle"),
    [
        ([1.0, 2.0, 3.0], "one surrogate reward per arm"),
        ([1.0, 2.0, 3.0, math.nan], "NaN"),
        ([1.0, 2.0, 3.0, math.inf], "finite"),
    ],
)
def test_prior_rejects_bad_rewards(rewards, needle):
    with pytest.raises(ValueError, match=needle):
        BestResponse(attacks=("a", "b")).prior(rewards)


def test_prior_only_before_the_first_round():
    s = BestResponse(attacks=("a", "b"))
    s.update(ExpertView(round=0, sigma=0.54, winner=None, learner_reward=0.0, attack="a"))
    with pytest.raises(ValueError, match="before the first round"):
        s.prior([0.0] * 4)


@pytest.mark.parametrize("bad", ["mean", "", None])
def test_best_response_rejects_an_unknown_utility(bad):
    with pytest.raises(ValueError, match="utility"):
        BestResponse(utility=bad)
