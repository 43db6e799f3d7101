"""The best-response expert and the fixed:SIGMA experts."""

import numpy as np
import pytest

from components.strategies import (
    BestResponse,
    ExpertView,
    FixedSigma,
    check_expert_strategy,
    fixed_sigma_of,
    make_expert_strategy,
)


def _play(strategy, payoff, rounds, seed=0):
    rng = np.random.default_rng(seed)
    for r in range(rounds):
        sigma, attack = strategy.move(rng)
        strategy.update(ExpertView(round=r, sigma=sigma, winner="learner",
                                   learner_reward=payoff[(sigma, attack)], attack=attack))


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


@pytest.mark.parametrize("name, sigma", [("fixed:0.54", 0.54), ("fixed:0", 0.0), ("fixed:1", 1.0)])
def test_fixed_sigma_names(name, sigma):
    assert fixed_sigma_of(name) == sigma
    s = make_expert_strategy(name)
    assert isinstance(s, FixedSigma) and s.choose(np.random.default_rng(0)) == sigma
    check_expert_strategy(name)


@pytest.mark.parametrize("name", ["fixed:abc", "fixed:1.5", "fixed:-0.1", "fixed:", "nope"])
def test_bad_expert_names(name):
    with pytest.raises(ValueError):
        check_expert_strategy(name)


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
            s.update(ExpertView(round=r, sigma=0.5, winner=None, learner_reward=reward,
                                attack=attack))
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
        s.update(ExpertView(round=r, sigma=sigma, winner=None, learner_reward=reward,
                            attack=attack))
    p = s.probabilities()
    assert s.arms[int(np.argmax(p))] == damaging and p.max() > 0.5


@pytest.mark.parametrize("bad", ["mean", "", None])
def test_best_response_rejects_an_unknown_utility(bad):
    with pytest.raises(ValueError, match="utility"):
        BestResponse(utility=bad)
