"""Shared helpers of the strategy tests: hand-made views, a deterministic fake opponent, factories."""

import json
import math

import numpy as np

from components.strategies import (
    AcceptAll,
    Exp3Sigma,
    ExpertView,
    FixedSigma,
    FixedThresholds,
    HedgeThresholds,
    LearnerView,
    PaperRule,
    PaperRuleThresholds,
    RandomSigma,
    RegretMatchingSigma,
    RegretMatchingThresholds,
)


def ev(winner, reward=0.0, sigma=0.5, rnd=0):
    return ExpertView(round=rnd, sigma=sigma, winner=winner, learner_reward=reward)


def lv(winner, reward=0.0, scales=(1.0, 1.0), rnd=0, accepted=0.5):
    return LearnerView(
        round=rnd,
        o_scale=scales[0],
        f_scale=scales[1],
        winner=winner,
        reward=reward,
        accepted_fraction=accepted,
    )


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
    "accept-all": AcceptAll,
    "fixed": lambda: FixedThresholds(0.75, 1.5),
    "fixed-inf": lambda: FixedThresholds(math.inf, 1.0),
    "paper": PaperRuleThresholds,
    "paper-pair": lambda: PaperRuleThresholds(start=(0.5, 2.0), factor=0.5, lo=0.3, hi=3.0),
    "hedge": HedgeThresholds,
    "hedge-offdiag": lambda: HedgeThresholds(
        grid=((0.5, 2.0), (2.0, 0.5), (math.inf, 1.0)), gamma=0.2, eta=0.3, win_weight=0.0
    ),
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


def strict_json(d):
    """``d`` through strict JSON (no NaN or infinity) and back."""
    return json.loads(json.dumps(d, allow_nan=False))
