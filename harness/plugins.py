"""The built-in sweep learner variants that need only T_C and the demonstrations, as
:class:`components.plugins.Defence` objects.

The sweep itself runs the built-in variants in
:meth:`harness.distributed.actors.LearnerActor.sweep_fit` (a fresh learner built once per
seed and actor, then cloned); :class:`BuiltinDefence` computes the same fit from a learner
built for the call, through the same functions, so that a built-in variant can be used
wherever a :class:`~components.plugins.Defence` is expected (e.g. compared with a plug-in
on the same data). ``guarded`` (it keeps a split of T_C across points) and ``oracle``
(it is given the ground truth, which a defence never sees) are not among them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from components.certified import fit_partition_aggregation
from components.learner import DefendedLearner
from components.plugins import DefenceContext
from components.policies import PolicyWeights, stack_transitions
from components.repair import repair_decisions
from components.training import train_bc
from components.types import PartitionDecision, Trajectory
from harness.distributed.actor_data import CERTIFIED_K, robust_decisions

__all__ = ["BUILTIN_DEFENCES", "BuiltinDefence"]

BUILTIN_DEFENCES = (
    "no-defence",
    "trusted-only",
    "defended",
    "robust",
    "partition-rule",
    "repair",
    "certified",
)
"""The built-in variants :class:`BuiltinDefence` adapts."""


class BuiltinDefence:
    """The built-in variant ``context.name`` as a :class:`~components.plugins.Defence`: the
    fit :meth:`LearnerActor.sweep_fit` makes for it, with ``context.seed`` (the generator
    passed to :meth:`fit` is not used: the built-in variants draw from the seed)."""

    def __init__(self, context: DefenceContext) -> None:
        if context.name not in BUILTIN_DEFENCES:
            raise ValueError(
                f"no built-in defence {context.name!r}; choose from {', '.join(BUILTIN_DEFENCES)}"
            )
        self.name = context.name
        self.seed = int(context.seed)
        self.cfg = context.learner

    def fit(
        self,
        trusted: Sequence[Trajectory],
        demonstrations: Sequence[Trajectory],
        rng: np.random.Generator,
    ) -> tuple[PolicyWeights, tuple[PartitionDecision, ...]]:
        name, seed, cfg, demos = self.name, self.seed, self.cfg, list(demonstrations)
        if name == "no-defence":
            obs, acts, w = stack_transitions(demos)
            policy = train_bc(
                obs, acts, w, seed=seed, epochs=cfg.epochs, min_updates=cfg.min_updates
            )
            return policy.weights(), ()
        if name == "certified":
            policy = fit_partition_aggregation(
                demos,
                CERTIFIED_K,
                seed=seed,
                epochs=cfg.epochs,
                min_updates=cfg.min_updates,
                hidden=cfg.hidden,
            )
            return policy.weights(), ()
        fresh = DefendedLearner(list(trusted), cfg, seed=seed)
        if name == "trusted-only":
            return fresh.policy.weights(), ()
        if name == "defended":
            learned, decisions = fresh.clone().fit(demos)
        elif name == "partition-rule":
            learned, decisions = fresh.clone().fit(demos, *fresh.default_thresholds())
        elif name == "robust":
            decisions = robust_decisions(fresh, trusted, demos)
            learned = fresh.clone().update(demos, decisions)
        else:  # repair
            decisions, _ = repair_decisions(demos, fresh.scorer, fresh.cfg, seed=seed)
            learned = fresh.clone().update(demos, decisions)
        return learned.weights(), tuple(decisions)
