"""What each player observes, and the utilities (components.strategies.views)."""

import math

import numpy as np
import pytest

from components.strategies import (
    ACCEPT_ALL,
    ExpertView,
    LearnerView,
    expert_utility,
    learner_utility,
)
from tests.components.strategies.helpers import (
    ev,
    lv,
)


def test_views_are_frozen_and_converted():
    v = ExpertView(np.int64(3), np.float64(0.27), "expert", np.float32(12.5))
    assert (type(v.round), type(v.sigma), type(v.learner_reward)) == (int, float, float)
    with pytest.raises(AttributeError):
        v.sigma = 0.3  # type: ignore[misc]
    w = lv("learner", scales=ACCEPT_ALL)
    assert w.o_scale == math.inf and w.f_scale == math.inf


@pytest.mark.parametrize(
    "kw",
    [
        dict(winner="bob"),
        dict(sigma=1.5),
        dict(sigma=math.nan),
        dict(sigma=-0.1),
        dict(learner_reward=math.nan),
        dict(learner_reward=math.inf),
        dict(round=-1),
    ],
)
def test_expert_view_rejects(kw):
    base = dict(round=0, sigma=0.5, winner="expert", learner_reward=0.0)
    with pytest.raises(ValueError):
        ExpertView(**{**base, **kw})


@pytest.mark.parametrize(
    "kw",
    [
        dict(winner=None),
        dict(winner="draw"),
        dict(o_scale=0.0),
        dict(f_scale=-1.0),
        dict(o_scale=math.nan),
        dict(reward=math.nan),
        dict(accepted_fraction=1.5),
        dict(accepted_fraction=math.nan),
        dict(round=-2),
    ],
)
def test_learner_view_rejects(kw):
    base = dict(
        round=0, o_scale=1.0, f_scale=1.0, winner="learner", reward=0.0, accepted_fraction=0.5
    )
    with pytest.raises(ValueError):
        LearnerView(**{**base, **kw})


@pytest.mark.parametrize(
    ("winner", "reward", "u"),
    [
        ("expert", 300.0, 1.0),
        ("learner", -700.0, 0.0),
        (None, 320.0, 0.0),
        (None, -800.0, 1.0),
        (None, -240.0, 0.5),
        (None, 1000.0, 0.0),
        (None, -5000.0, 1.0),
        (None, 40.0, 0.25),
    ],
)
def test_expert_utility(winner, reward, u):
    assert expert_utility(ev(winner, reward)) == pytest.approx(u, abs=1e-15)


@pytest.mark.parametrize(
    ("winner", "reward", "w", "u"),
    [
        ("learner", 320.0, 0.5, 1.0),
        ("expert", -800.0, 0.5, 0.0),
        ("learner", -240.0, 0.5, 0.75),
        ("expert", -240.0, 0.5, 0.25),
        ("expert", 5000.0, 0.5, 0.5),
        ("learner", -240.0, 1.0, 1.0),
        ("learner", 40.0, 0.0, 0.75),
    ],
)
def test_learner_utility(winner, reward, w, u):
    assert learner_utility(lv(winner, reward), w) == pytest.approx(u, abs=1e-15)
