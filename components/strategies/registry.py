"""The strategies by name: registries, constructors and name checks."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from components.strategies import expert, learner
from components.strategies.base import ExpertStrategy, LearnerStrategy
from components.strategies.params import sigma_value

__all__ = [
    "EXPERT_STRATEGIES",
    "LEARNER_STRATEGIES",
    "RENAMED_LEARNER_STRATEGIES",
    "check_expert_strategy",
    "fixed_sigma_of",
    "make_expert_strategy",
    "make_learner_strategy",
]

EXPERT_STRATEGIES: dict[str, Callable[..., ExpertStrategy]] = {
    "fixed": expert.FixedSigma,
    "paper": expert.PaperRule,
    "random": expert.RandomSigma,
    "exp3": expert.Exp3Sigma,
    "regret": expert.RegretMatchingSigma,
    "best": expert.BestResponse,
}
"""Expert strategy constructors by name. ``fixed:SIGMA`` (e.g. ``fixed:0.54``) names a
fixed expert of that sigma (:func:`make_expert_strategy`)."""

LEARNER_STRATEGIES: dict[str, Callable[..., LearnerStrategy]] = {
    "accept-all": learner.AcceptAll,
    "fixed": learner.FixedThresholds,
    "paper": learner.PaperRuleThresholds,
    "hedge": learner.HedgeThresholds,
    "regret": learner.RegretMatchingThresholds,
}
"""Learner strategy constructors by name (they accept the JSON ``config()`` forms,
e.g. ``"inf"`` for an infinite scale)."""

RENAMED_LEARNER_STRATEGIES: dict[str, str] = {"no-defence": "accept-all"}
"""Former learner strategy names -> their current names. ``"no-defence"`` also names a
learner *variant* of ``lfd-arena sweep`` (plain behaviour cloning on every demonstration),
which is not this strategy (Algorithm 1's chained learner accepting every partition).
The harness maps a former name in a tournament configuration (command line, TOML file, a
recording's run configuration) to its current one with a note on stderr
(:mod:`harness.config`); :func:`make_learner_strategy` refuses it. What a rename must not
change, the random streams of the matches, is keyed on the former name
(:data:`harness.game.RNG_NAMES`)."""


def _make(registry: dict[str, Callable[..., Any]], kind: str, name: str, kw: dict[str, Any]) -> Any:
    if kind == "learner" and name in RENAMED_LEARNER_STRATEGIES:
        raise ValueError(
            f"learner strategy {name!r} was renamed {RENAMED_LEARNER_STRATEGIES[name]!r}"
        )
    if name not in registry:
        raise ValueError(f"unknown {kind} strategy {name!r}; choose from {', '.join(registry)}")
    try:
        return registry[name](**kw)
    except TypeError as exc:
        raise ValueError(f"bad arguments for {kind} strategy {name!r}: {exc}") from None


def fixed_sigma_of(name: str) -> float | None:
    """The sigma of an expert named ``fixed:SIGMA``; None for any other name. A malformed
    sigma is a ValueError."""
    if not name.startswith("fixed:"):
        return None
    text = name[len("fixed:") :]
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expert strategy {name!r}: {text!r} is not a sigma") from None
    return sigma_value(value)


def check_expert_strategy(name: str) -> None:
    """Raise a one-line ValueError unless ``name`` is a known expert strategy."""
    if fixed_sigma_of(name) is None and name not in EXPERT_STRATEGIES:
        raise ValueError(
            f"unknown expert strategy {name!r}; choose from "
            f"{', '.join(EXPERT_STRATEGIES)} or fixed:SIGMA"
        )


def make_expert_strategy(name: str, **kw: Any) -> ExpertStrategy:
    """Build the expert strategy registered as ``name`` with keyword arguments ``kw``
    (``fixed:SIGMA``: a :class:`FixedSigma` of that sigma)."""
    sigma = fixed_sigma_of(name)
    if sigma is not None:
        return expert.FixedSigma(sigma)
    return _make(EXPERT_STRATEGIES, "expert", name, kw)


def make_learner_strategy(name: str, **kw: Any) -> LearnerStrategy:
    """Build the learner strategy registered as ``name`` with keyword arguments ``kw``."""
    return _make(LEARNER_STRATEGIES, "learner", name, kw)
