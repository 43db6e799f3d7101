"""Plug-in attacks, defences and strategies: their interfaces, and a name resolved to its class.

A run names each attack, defence (a sweep's learner variant) and strategy by a string. A
built-in name is resolved where it always was (:func:`components.attacks.make_attack`,
:func:`components.adaptive.check_attack`, :mod:`components.strategies.registry`,
:class:`harness.distributed.actors.LearnerActor`); any other name is one of

- ``package.module:Name``: ``Name`` in that module, imported with :mod:`importlib` in the
  process that builds the object (a Ray worker imports it by name, so only the string
  travels); the module is looked up on ``sys.path`` and in the current directory (where
  a local Ray instance's workers run, their ``sys.path`` starting there);
- a name of a Python entry point in the kind's group (:attr:`PluginKind.group`:
  ``lfd_arena.attacks``, ``lfd_arena.defences``, ``lfd_arena.expert_strategies``,
  ``lfd_arena.learner_strategies``), so that an installed distribution adds names.

Either must be a class that satisfies the kind's interface: :class:`AttackPlugin` (built
as ``Name(AttackContext)``), :class:`Defence` (built as ``Name(DefenceContext)``), or a
subclass of :class:`components.strategies.base.ExpertStrategy` /
:class:`~components.strategies.base.LearnerStrategy` (built with the strategy's keyword
arguments). An unknown name, a module that does not import, a missing attribute or an
object that is not such a class is a one-line :class:`PluginError` (a ValueError).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import os
import re
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from components.env import Policy
from components.learner_config import LearnerConfig
from components.policies import PolicyWeights
from components.types import Modification, PartitionDecision, Trajectory

if TYPE_CHECKING:
    from components.attacks import CostScale

__all__ = [
    "ATTACK",
    "DEFENCE",
    "EXPERT_STRATEGY",
    "LEARNER_STRATEGY",
    "AttackContext",
    "AttackPlugin",
    "Defence",
    "DefenceContext",
    "PluginError",
    "PluginKind",
    "build_defence",
    "check_fit",
    "entry_point_names",
    "is_ref",
    "load_plugin",
]


class PluginError(ValueError):
    """A plug-in name that does not resolve to a class of its kind's interface (one line)."""


@dataclasses.dataclass(frozen=True)
class PluginKind:
    """One kind of plug-in: how it is named in errors, its entry-point group and the
    methods its class must define."""

    label: str
    """e.g. ``attack``, as an error names it."""
    group: str
    """The Python entry-point group whose names add plug-ins of this kind."""
    methods: tuple[str, ...]
    """The callables the class must have."""


ATTACK = PluginKind("attack", "lfd_arena.attacks", ("apply",))
DEFENCE = PluginKind("learner", "lfd_arena.defences", ("fit",))
"""A defence is a sweep's learner variant: its errors name it a learner, as the built-in ones."""
EXPERT_STRATEGY = PluginKind(
    "expert strategy", "lfd_arena.expert_strategies", ("choose", "update", "config")
)
LEARNER_STRATEGY = PluginKind(
    "learner strategy", "lfd_arena.learner_strategies", ("choose", "update", "config")
)


@dataclasses.dataclass(frozen=True)
class AttackContext:
    """What a plug-in attack is built with, per seed, in the expert's worker process: what
    :func:`components.attacks.make_attack` gives the built-in attacks."""

    name: str
    """The name the run gave the attack (a ``module:Name`` ref or an entry point's name);
    an attack should write it as :attr:`Modification.attack`."""
    expert: Policy
    """The expert's own policy (e.g. to choose wrong actions)."""
    scale: CostScale
    """The clean pool's cost units: ``scale.cost(old, new)`` is a modification's cost."""
    reward_model: Callable[[Trajectory], np.ndarray] | None
    """Trajectory -> (T,) reward-gradient norms of the seed's learned reward model."""
    flip_frac: float
    """The run's fraction of a modified trajectory's steps to alter."""
    locality: str
    """``trajectory`` or ``partition`` (see :mod:`components.attacks`)."""
    n_partitions: int
    """The learner's N."""


@runtime_checkable
class AttackPlugin(Protocol):
    """An attack: given the clean trajectories the expert sends (a round's batch, its DAgger
    labels or a sweep's whole pool), a strength sigma in [0, 1] and a generator, it returns
    the demonstrations as the learner receives them (all of them, in the same order, each
    under its original id) and one :class:`~components.types.Modification` per modified
    one: the ground truth, seen by the referee and the recording, never by the learner.
    Every draw must come from ``rng``, so results depend on the seed alone. The built-in
    attacks (:mod:`components.attacks`, :mod:`components.adaptive`) are of this shape."""

    name: str

    def apply(
        self, trajs: Sequence[Trajectory], sigma: float, rng: np.random.Generator
    ) -> tuple[list[Trajectory], list[Modification]]: ...


@dataclasses.dataclass(frozen=True)
class DefenceContext:
    """What a plug-in defence is built with, in the learner's worker process."""

    name: str
    """The name the run gave the defence (its learner variant's name)."""
    seed: int
    """The point's seed (its fits should be a function of it)."""
    learner: LearnerConfig
    """The run's learner configuration (epochs, min_updates, hidden, n_partitions...)."""


@runtime_checkable
class Defence(Protocol):
    """A learner variant of a sweep: it sees the trusted clean set T_C and the
    demonstrations (never a :class:`~components.types.Modification`, never the ground
    truth) and returns the policy it learned, as weights
    (:class:`components.policies.PolicyWeights`, e.g. ``MLPPolicy.weights()``), and its
    per-partition decisions (empty for a defence that decides nothing; each names the
    demonstration's ``traj_id`` and partition, see
    :class:`~components.types.PartitionDecision`)."""

    def fit(
        self,
        trusted: Sequence[Trajectory],
        demonstrations: Sequence[Trajectory],
        rng: np.random.Generator,
    ) -> tuple[PolicyWeights, Sequence[PartitionDecision]]: ...


_REF = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


def is_ref(name: str) -> bool:
    """Whether ``name`` is of the form ``package.module:Name``."""
    return bool(_REF.match(name))


def entry_point_names(kind: PluginKind) -> tuple[str, ...]:
    """The names the installed distributions register in ``kind``'s group, sorted."""
    return tuple(sorted({ep.name for ep in importlib.metadata.entry_points(group=kind.group)}))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def _import_ref(kind: PluginKind, name: str) -> Any:
    module, _, attr = name.partition(":")
    here = os.getcwd()
    if "" not in sys.path and here not in sys.path:
        sys.path.append(here)  # as in a Ray worker, whose sys.path starts with its directory
    try:
        obj: Any = importlib.import_module(module)
    except Exception as exc:  # any failure of the user's module: one line naming it
        raise PluginError(
            f"{kind.label} {name!r}: cannot import module {module!r} ({_one_line(exc)})"
        ) from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PluginError(f"{kind.label} {name!r}: module {module!r} has no {attr!r}")
        obj = getattr(obj, part)
    return obj


def _entry_point(kind: PluginKind, name: str, builtins: Sequence[str]) -> Any:
    found = [ep for ep in importlib.metadata.entry_points(group=kind.group) if ep.name == name]
    if not found:
        known = ", ".join([*builtins, *entry_point_names(kind)])
        raise PluginError(f"unknown {kind.label} {name!r}; choose from {known} or module:Name")
    try:
        return found[0].load()
    except Exception as exc:  # the entry point's module or attribute: one line naming it
        raise PluginError(
            f"{kind.label} {name!r}: entry point {found[0].value!r} of {kind.group} does not "
            f"load ({_one_line(exc)})"
        ) from None


def load_plugin(
    kind: PluginKind, name: str, builtins: Sequence[str] = (), base: type | None = None
) -> type:
    """The class ``name`` resolves to (a ``module:Name`` ref, else an entry point of
    ``kind``'s group), checked against ``kind``'s interface (and a subclass of ``base``
    when given). ``builtins``: the built-in names, for the error of an unknown name."""
    obj = _import_ref(kind, name) if is_ref(name) else _entry_point(kind, name, builtins)
    what = f"{kind.label} {name!r}"
    if not isinstance(obj, type):
        raise PluginError(f"{what} is a {type(obj).__name__}, not a class")
    if base is not None and not issubclass(obj, base):
        raise PluginError(f"{what}: {obj.__name__} is not a subclass of {base.__name__}")
    missing = [m for m in kind.methods if not callable(getattr(obj, m, None))]
    if missing:
        raise PluginError(f"{what}: {obj.__name__} has no method {', '.join(missing)}")
    return obj


def build_defence(context: DefenceContext) -> Defence:
    """The plug-in defence ``context.name`` (a ``module:Name`` ref or an entry point of
    ``lfd_arena.defences``) built with ``context``; else a one-line :class:`PluginError`."""
    defence = load_plugin(DEFENCE, context.name)(context)
    if not isinstance(defence, Defence):
        raise PluginError(f"learner {context.name!r} built a {type(defence).__name__}: no fit")
    return defence


def check_fit(name: str, fitted: Any) -> tuple[PolicyWeights, tuple[PartitionDecision, ...]]:
    """A defence's :meth:`Defence.fit` result checked: (weights, decisions), else a one-line
    :class:`PluginError` naming the defence."""
    if not (isinstance(fitted, tuple) and len(fitted) == 2):
        raise PluginError(f"learner {name!r}: fit must return (weights, decisions)")
    weights, decisions = fitted
    if not isinstance(weights, PolicyWeights):
        raise PluginError(
            f"learner {name!r}: fit returned a {type(weights).__name__}, not PolicyWeights"
        )
    decisions = tuple(decisions)
    bad = [type(d).__name__ for d in decisions if not isinstance(d, PartitionDecision)]
    if bad:
        raise PluginError(f"learner {name!r}: a decision is a {bad[0]}, not a PartitionDecision")
    return weights, decisions
