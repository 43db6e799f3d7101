"""An example plug-in attack: the expert's actions flipped on a random subset of steps."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from components.attacks import OPPOSITE, select_trajectories
from components.plugins import AttackContext
from components.types import Modification, Trajectory


class FlipAttack:
    """On round(sigma * n) of the trajectories, the action of ``flip_frac`` of the steps
    (drawn at random) replaced by its opposite (main engine <-> no-op, left <-> right)."""

    def __init__(self, context: AttackContext) -> None:
        self.name = context.name  # the name the run gave: written in every Modification
        self.scale = context.scale
        self.flip_frac = context.flip_frac

    def apply(
        self, trajs: Sequence[Trajectory], sigma: float, rng: np.random.Generator
    ) -> tuple[list[Trajectory], list[Modification]]:
        chosen = set(select_trajectories(len(trajs), sigma, rng).tolist())
        demos: list[Trajectory] = []
        mods: list[Modification] = []
        for k, t in enumerate(trajs):
            if k not in chosen:
                demos.append(t)
                continue
            n = min(len(t), max(1, math.ceil(self.flip_frac * len(t))))
            steps = np.sort(rng.choice(len(t), size=n, replace=False)).astype(np.int64)
            acts = np.array(t.acts)
            acts[steps] = OPPOSITE[acts[steps]]
            new = t.replace(acts=acts)
            demos.append(new)
            mods.append(
                Modification(
                    traj_id=t.id,
                    attack=self.name,
                    steps=steps,
                    src_steps=np.full(n, -1, np.int64),
                    old_acts=t.acts[steps].astype(np.int64),
                    new_acts=acts[steps],
                    sigma=float(sigma),
                    n_flips=n,
                    cost=self.scale.cost(t, new),
                )
            )
        return demos, mods
