"""The strategies by name: registries, constructors and name checks."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from components.plugins import (
    EXPERT_STRATEGY,
    LEARNER_STRATEGY,
    PluginKind,
    entry_point_names,
    is_ref,
    load_plugin,
)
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
    "plugin_strategy",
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


_PLUGIN_KINDS: dict[str, tuple[PluginKind, type]] = {
    "expert": (EXPERT_STRATEGY, ExpertStrategy),
    "learner": (LEARNER_STRATEGY, LearnerStrategy),
}


def plugin_strategy(kind: str, name: str, builtins: tuple[str, ...] = ()) -> type:
    """The plug-in strategy class ``name`` of ``kind`` (``expert`` or ``learner``): a
    ``module:Name`` ref or an entry point of ``lfd_arena.expert_strategies`` /
    ``lfd_arena.learner_strategies`` naming a subclass of the kind's base class
    (:mod:`components.plugins`); else a one-line ValueError."""
    plugin_kind, base = _PLUGIN_KINDS[kind]
    return load_plugin(plugin_kind, name, builtins, base)


def _make(registry: dict[str, Callable[..., Any]], kind: str, name: str, kw: dict[str, Any]) -> Any:
    if kind == "learner" and name in RENAMED_LEARNER_STRATEGIES:
        raise ValueError(
            f"learner strategy {name!r} was renamed {RENAMED_LEARNER_STRATEGIES[name]!r}"
        )
    make = registry[name] if name in registry else plugin_strategy(kind, name, tuple(registry))
    try:
        return make(**kw)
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


def check_expert_strategy(
    name: str,
    attacks: tuple[str, ...] = (),
    check_attack: Callable[[str], None] | None = None,
) -> None:
    """Raise a one-line ValueError unless ``name`` is a known expert strategy or a plug-in
    one (:func:`plugin_strategy`). ``attacks``: the attack names a ``fixed:SIGMA:ATTACK``
    may use (empty: any); ``check_attack``: instead, a check of its attack that raises a
    ValueError (e.g. :func:`components.adaptive.check_attack`, which knows plug-ins)."""
    if fixed_sigma_of(name) is None and name not in EXPERT_STRATEGIES:
        if not is_ref(name) and name not in entry_point_names(EXPERT_STRATEGY):
            raise ValueError(
                f"unknown expert strategy {name!r}; choose from "
                f"{', '.join(EXPERT_STRATEGIES)}, fixed:SIGMA, fixed:SIGMA:ATTACK or module:Name"
            )
        plugin_strategy("expert", name)
    attack = fixed_attack_of(name)
    if attack is not None and check_attack is not None:
        try:
            check_attack(attack)
        except ValueError as exc:
            raise ValueError(f"expert strategy {name!r}: {exc}") from None
    elif attack is not None and attacks and attack not in attacks:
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
    """Raise a one-line ValueError unless ``name`` is a known learner strategy or a plug-in
    one (:func:`plugin_strategy`)."""
    if fixed_scale_of(name) is None and name not in LEARNER_STRATEGIES:
        if not is_ref(name) and name not in entry_point_names(LEARNER_STRATEGY):
            raise ValueError(
                f"unknown learner strategy {name!r}; choose from "
                f"{', '.join(LEARNER_STRATEGIES)}, fixed:SCALE or module:Name"
            )
        plugin_strategy("learner", name)


def make_learner_strategy(name: str, **kw: Any) -> LearnerStrategy:
    """Build the learner strategy registered as ``name`` with keyword arguments ``kw``
    (``fixed:SCALE``: a :class:`FixedThresholds` of that scale on both thresholds)."""
    scale = fixed_scale_of(name)
    if scale is not None:
        return learner.FixedThresholds(scale, scale)
    return _make(LEARNER_STRATEGIES, "learner", name, kw)
