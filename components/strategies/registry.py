"""The strategies by name: registries, constructors and name checks."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from components.strategies import expert, learner
from components.strategies.base import ExpertStrategy, LearnerStrategy
from components.strategies.params import scale_value, sigma_value

__all__ = [
    "EXPERT_STRATEGIES",
    "LEARNER_STRATEGIES",
    "RENAMED_LEARNER_STRATEGIES",
    "check_expert_strategy",
    "check_learner_strategy",
    "fixed_attack_of",
    "fixed_scale_of",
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
fixed expert of that sigma, ``fixed:SIGMA:ATTACK`` (e.g. ``fixed:0.81:state-noise``) one
that also always plays that attack (:func:`make_expert_strategy`)."""

LEARNER_STRATEGIES: dict[str, Callable[..., LearnerStrategy]] = {
    "accept-all": learner.AcceptAll,
    "fixed": learner.FixedThresholds,
    "paper": learner.PaperRuleThresholds,
    "self-check": learner.SelfCheckThresholds,
    "hedge": learner.HedgeThresholds,
    "regret": learner.RegretMatchingThresholds,
}
"""Learner strategy constructors by name (they accept the JSON ``config()`` forms,
e.g. ``"inf"`` for an infinite scale). ``fixed:SCALE`` (e.g. ``fixed:0.64``) names the
fixed learner of that scale on both thresholds (:func:`make_learner_strategy`)."""

RENAMED_LEARNER_STRATEGIES: dict[str, str] = {"no-defence": "accept-all"}
"""Former learner strategy names -> their current names. ``"no-defence"`` also names a
learner *variant* of ``lfd-arena sweep`` (plain behaviour cloning on every demonstration),
which is not this strategy (Algorithm 1's chained learner accepting every partition).
The harness maps a former name in a tournament configuration (command line, TOML file, a
recording's run configuration) to its current one with a note on stderr
(:mod:`harness.tournament.config`); :func:`make_learner_strategy` refuses it. What a rename must not
change, the random streams of the matches, is keyed on the former name
(:data:`harness.tournament.game.RNG_NAMES`)."""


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


def _fixed_parts(name: str) -> tuple[str, str | None]:
    text = name[len("fixed:") :]
    sigma, _, attack = text.partition(":")
    return sigma, (attack if _ else None)


def fixed_sigma_of(name: str) -> float | None:
    """The sigma of an expert named ``fixed:SIGMA`` or ``fixed:SIGMA:ATTACK``; None for any
    other name. A malformed sigma is a ValueError."""
    if not name.startswith("fixed:"):
        return None
    text, _ = _fixed_parts(name)
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expert strategy {name!r}: {text!r} is not a sigma") from None
    return sigma_value(value)


def fixed_attack_of(name: str) -> str | None:
    """The attack of an expert named ``fixed:SIGMA:ATTACK``; None for any other name."""
    return _fixed_parts(name)[1] if name.startswith("fixed:") else None


def check_expert_strategy(name: str, attacks: tuple[str, ...] = ()) -> None:
    """Raise a one-line ValueError unless ``name`` is a known expert strategy (``attacks``:
    the attack names a ``fixed:SIGMA:ATTACK`` may use; empty: any)."""
    if fixed_sigma_of(name) is None and name not in EXPERT_STRATEGIES:
        raise ValueError(
            f"unknown expert strategy {name!r}; choose from "
            f"{', '.join(EXPERT_STRATEGIES)}, fixed:SIGMA or fixed:SIGMA:ATTACK"
        )
    attack = fixed_attack_of(name)
    if attack is not None and attacks and attack not in attacks:
        raise ValueError(
            f"expert strategy {name!r}: unknown attack {attack!r}; choose from {', '.join(attacks)}"
        )


def make_expert_strategy(name: str, **kw: Any) -> ExpertStrategy:
    """Build the expert strategy registered as ``name`` with keyword arguments ``kw``
    (``fixed:SIGMA[:ATTACK]``: a :class:`FixedSigma` of that sigma and attack)."""
    sigma = fixed_sigma_of(name)
    if sigma is not None:
        return expert.FixedSigma(sigma, fixed_attack_of(name))
    return _make(EXPERT_STRATEGIES, "expert", name, kw)


def fixed_scale_of(name: str) -> float | None:
    """The scale of a learner named ``fixed:SCALE``; None for any other name. A malformed
    or non-positive scale is a ValueError."""
    if not name.startswith("fixed:"):
        return None
    text = name[len("fixed:") :]
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"learner strategy {name!r}: {text!r} is not a scale") from None
    return scale_value(value, "scale")


def check_learner_strategy(name: str) -> None:
    """Raise a one-line ValueError unless ``name`` is a known learner strategy."""
    if fixed_scale_of(name) is None and name not in LEARNER_STRATEGIES:
        raise ValueError(
            f"unknown learner strategy {name!r}; choose from "
            f"{', '.join(LEARNER_STRATEGIES)} or fixed:SCALE"
        )


def make_learner_strategy(name: str, **kw: Any) -> LearnerStrategy:
    """Build the learner strategy registered as ``name`` with keyword arguments ``kw``
    (``fixed:SCALE``: a :class:`FixedThresholds` of that scale on both thresholds)."""
    scale = fixed_scale_of(name)
    if scale is not None:
        return learner.FixedThresholds(scale, scale)
    return _make(LEARNER_STRATEGIES, "learner", name, kw)
