"""The strategies by name (components.strategies.registry)."""

import numpy as np
import pytest

from components.strategies import (
    EXPERT_STRATEGIES,
    LEARNER_STRATEGIES,
    AcceptAll,
    Exp3Sigma,
    FixedSigma,
    FixedThresholds,
    HedgeThresholds,
    RandomSigma,
    check_expert_strategy,
    fixed_sigma_of,
    make_expert_strategy,
    make_learner_strategy,
)


def test_registries():
    assert set(EXPERT_STRATEGIES) == {"fixed", "paper", "random", "exp3", "regret", "best"}
    assert set(LEARNER_STRATEGIES) == {
        *("accept-all", "fixed", "paper", "self-check", "hedge", "regret")
    }
    assert isinstance(make_expert_strategy("fixed", sigma=0.54), FixedSigma)
    assert isinstance(make_expert_strategy("exp3", gamma=0.2), Exp3Sigma)
    assert isinstance(make_learner_strategy("accept-all"), AcceptAll)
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
    with pytest.raises(
        ValueError, match=r"unknown learner strategy 'hedgehog'; choose from .*accept-all"
    ):
        make_learner_strategy("hedgehog")


@pytest.mark.parametrize(
    ("maker", "name", "kw"),
    [
        (make_expert_strategy, "fixed", {}),
        (make_expert_strategy, "paper", {"speed": 2}),
        (make_learner_strategy, "accept-all", {"o_scale": 1.0}),
    ],
)
def test_bad_strategy_arguments(maker, name, kw):
    with pytest.raises(ValueError, match="bad arguments"):
        maker(name, **kw)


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


def test_validation_messages_are_one_line():
    for build in (
        lambda: FixedSigma(2.0),
        lambda: Exp3Sigma(gamma=0),
        lambda: RandomSigma([]),
        lambda: FixedThresholds(-1.0),
        lambda: HedgeThresholds(grid=[(1, 2, 3)]),
    ):
        with pytest.raises(ValueError) as info:
            build()
        assert "\n" not in str(info.value) and str(info.value)


def test_a_fixed_expert_may_name_its_attack():
    from components.strategies import fixed_attack_of

    s = make_expert_strategy("fixed:0.81:state-noise")
    assert s.move(np.random.default_rng(0)) == (0.81, "state-noise")
    assert fixed_sigma_of("fixed:0.81:state-noise") == 0.81
    assert fixed_attack_of("fixed:0.81:state-noise") == "state-noise"
    assert fixed_attack_of("fixed:0.81") is None and fixed_attack_of("best") is None
    # without an attack, the run's (None)
    assert make_expert_strategy("fixed:0.54").move(np.random.default_rng(0)) == (0.54, None)
    check_expert_strategy("fixed:0.81:mimicry", ("mimicry", "state-noise"))
    with pytest.raises(ValueError, match="unknown attack 'bogus'"):
        check_expert_strategy("fixed:0.81:bogus", ("mimicry", "state-noise"))


def test_a_fixed_learner_may_name_its_scale():
    from components.strategies import check_learner_strategy, fixed_scale_of, make_learner_strategy

    s = make_learner_strategy("fixed:0.64")
    assert s.choose(np.random.default_rng(0)) == (0.64, 0.64)
    assert fixed_scale_of("fixed:0.64") == 0.64 and fixed_scale_of("paper") is None
    check_learner_strategy("fixed:2")
    for bad in ("fixed:0", "fixed:-1", "fixed:x", "fixed:", "nope"):
        with pytest.raises(ValueError):
            check_learner_strategy(bad)
