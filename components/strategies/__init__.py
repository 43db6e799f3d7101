"""The two players' strategies in the demonstration game: views, bandits, expert, learner, registry.

``from components.strategies import X`` gives every public name of the submodules:
:mod:`~components.strategies.views` (what a player observes, utilities),
:mod:`~components.strategies.bandits` (EXP3, regret matching),
:mod:`~components.strategies.base` (the strategy interfaces),
:mod:`~components.strategies.expert` (the expert's strategies),
:mod:`~components.strategies.learner` (the learner's strategies) and
:mod:`~components.strategies.registry` (strategies by name). The meta-game solver is
:mod:`components.metagame`.
"""

from __future__ import annotations

from components.strategies.base import ExpertStrategy, LearnerStrategy
from components.strategies.expert import (
    BEST_RESPONSE_UTILITIES,
    DEFAULT_SIGMA_GRID,
    BestResponse,
    Exp3Sigma,
    FixedSigma,
    PaperRule,
    RandomSigma,
    RegretMatchingSigma,
)
from components.strategies.learner import (
    ACCEPT_ALL,
    DEFAULT_THRESHOLD_GRID,
    AcceptAll,
    FixedThresholds,
    HedgeThresholds,
    PaperRuleThresholds,
    RegretMatchingThresholds,
    SelfCheckThresholds,
)
from components.strategies.registry import (
    EXPERT_STRATEGIES,
    LEARNER_STRATEGIES,
    RENAMED_LEARNER_STRATEGIES,
    check_expert_strategy,
    check_learner_strategy,
    fixed_attack_of,
    fixed_scale_of,
    fixed_sigma_of,
    make_expert_strategy,
    make_learner_strategy,
)
from components.strategies.views import (
    REWARD_MAX,
    REWARD_MIN,
    ExpertView,
    LearnerView,
    expert_utility,
    learner_utility,
)

__all__ = [
    "ACCEPT_ALL",
    "BEST_RESPONSE_UTILITIES",
    "DEFAULT_SIGMA_GRID",
    "DEFAULT_THRESHOLD_GRID",
    "EXPERT_STRATEGIES",
    "LEARNER_STRATEGIES",
    "RENAMED_LEARNER_STRATEGIES",
    "REWARD_MAX",
    "REWARD_MIN",
    "AcceptAll",
    "BestResponse",
    "Exp3Sigma",
    "ExpertStrategy",
    "ExpertView",
    "FixedSigma",
    "FixedThresholds",
    "HedgeThresholds",
    "LearnerStrategy",
    "LearnerView",
    "PaperRule",
    "PaperRuleThresholds",
    "RandomSigma",
    "RegretMatchingSigma",
    "RegretMatchingThresholds",
    "SelfCheckThresholds",
    "check_expert_strategy",
    "check_learner_strategy",
    "expert_utility",
    "fixed_attack_of",
    "fixed_scale_of",
    "fixed_sigma_of",
    "learner_utility",
    "make_expert_strategy",
    "make_learner_strategy",
]
