"""An example plug-in defence: demonstrations that disagree with T_C's policy rejected."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from components.plugins import DefenceContext
from components.policies import PolicyWeights, stack_transitions
from components.training import train_bc
from components.types import PartitionDecision, Trajectory, Verdict, partition_bounds

THRESHOLD = 0.35
"""Largest share of a demonstration's steps whose action may differ from T_C's policy."""


class AgreementDefence:
    """Behaviour cloning on T_C, then on T_C and every demonstration whose actions agree
    with that first policy on at least ``1 - THRESHOLD`` of its steps (all its partitions
    accepted); the others are rejected whole."""

    def __init__(self, context: DefenceContext) -> None:
        self.cfg = context.learner

    def _bc(self, trajs: Sequence[Trajectory], rng: np.random.Generator):
        obs, acts, w = stack_transitions(list(trajs))
        seed = int(rng.integers(2**31))
        cfg = self.cfg
        return train_bc(obs, acts, w, seed=seed, epochs=cfg.epochs, min_updates=cfg.min_updates)

    def fit(
        self,
        trusted: Sequence[Trajectory],
        demonstrations: Sequence[Trajectory],
        rng: np.random.Generator,
    ) -> tuple[PolicyWeights, list[PartitionDecision]]:
        base = self._bc(trusted, rng)
        decisions: list[PartitionDecision] = []
        kept: list[Trajectory] = []
        for t in demonstrations:
            disagree = float(np.mean(np.asarray(base.predict(t.obs[:-1])) != t.acts))
            ok = disagree <= THRESHOLD
            kept += [t] if ok else []
            bounds = partition_bounds(len(t), self.cfg.n_partitions)
            for i in range(self.cfg.n_partitions):
                decisions.append(
                    PartitionDecision(
                        round=0,
                        traj_id=t.id,
                        partition=i,
                        start=int(bounds[i]),
                        stop=int(bounds[i + 1]),
                        occupancy=disagree,  # the statistic this defence tests
                        frechet=0.0,
                        o_thr=THRESHOLD,
                        f_thr=math.inf,
                        verdict=Verdict.ACCEPT_HI if ok else Verdict.REJECT,
                        beta=1.0 if ok else 0.0,
                    )
                )
        return self._bc([*trusted, *kept], rng).weights(), decisions
