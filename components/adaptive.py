"""Attacks that know the defence: each searches, per demonstration, for the strongest
modification that its own copy of the learner's filter accepts.

Threat model
    The attacker knows Algorithm 1, :class:`~components.learner_config.LearnerConfig` and
    its defaults, the transition check (:mod:`components.transitions`) and the code. It
    does not know the learner's trusted set T_C or its seeds. It generates clean
    trajectories of its own (reset seeds disjoint from T_C's and from the pool's) and fits
    the same filter on them: :class:`SurrogateFilter`, the learner's default decision
    (default thresholds, demonstration-level check, the count of rejected partitions and,
    with ``transitions``, the transition check) computed from the attacker's own set.

Search
    Every attack has ``n_levels`` strengths, a geometric grid from its largest
    (``max_level``) down to a 64th of it. For each demonstration it modifies, it finds by
    bisection over the levels the strongest one whose altered partitions its surrogate
    accepts, and sends it; a demonstration for which no level passes is sent unmodified
    (and is not a modified demonstration). ``n_levels`` is the attack's search budget:
    doubling it refines the grid between the same bounds.

The four attacks
    - ``adaptive-gradient``: Algorithm 2's action overwrites at the highest reward-gradient
      steps, the level being the fraction of steps overwritten;
    - ``mimicry``: the recorded action replaced, at the steps where the attacker's own
      clone of the expert pi_C is least sure (smallest gap between its two largest
      logits), by pi_C's most likely other action; the level is the fraction of steps;
    - ``adaptive-state``: the states shifted in place, x and angle by ``level`` standard
      deviations of the pool, the actions kept; the shift is the same at every step it
      covers, so the states still follow one another and only its ends break the
      physics the transition check tests;
    - ``low-intensity``: ``adaptive-gradient`` on every demonstration (sigma 1), with its
      largest level ``sigma * max_level`` (the budget sigma becomes an intensity).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from components.attacks import (
    ATTACKS,
    CostScale,
    RewardGradientAttack,
    check_locality,
    check_sigma,
    local_window,
    select_trajectories,
)
from components.env import Policy
from components.learner_config import LearnerConfig
from components.plugins import ATTACK, entry_point_names, load_plugin
from components.policies import MLPPolicy, stack_transitions
from components.scoring import PartitionScorer, decide_demonstration
from components.training import train_bc
from components.transitions import TransitionCheck
from components.types import Modification, Trajectory, Verdict, partition_bounds

__all__ = [
    "ADAPTIVE_ATTACKS",
    "ALL_ATTACKS",
    "OWN_SETS",
    "SHIFT_DIMS",
    "AdaptiveAttack",
    "SurrogateFilter",
    "attack_names",
    "check_attack",
    "make_adaptive_attack",
]

ADAPTIVE_ATTACKS = ("adaptive-gradient", "mimicry", "adaptive-state", "low-intensity")
"""Names of the attacks that know the defence."""
ALL_ATTACKS = (*ATTACKS, *ADAPTIVE_ATTACKS)
"""Every attack of the project: the fixed ones of :mod:`components.attacks` and these."""


def attack_names() -> tuple[str, ...]:
    """Every attack name a run may use besides ``module:Name`` refs: :data:`ALL_ATTACKS`
    and the names of the installed ``lfd_arena.attacks`` entry points."""
    return (*ALL_ATTACKS, *(n for n in entry_point_names(ATTACK) if n not in ALL_ATTACKS))


def check_attack(name: str) -> None:
    """Raise a one-line ValueError unless ``name`` is a built-in attack or resolves to a
    plug-in attack class (:func:`components.plugins.load_plugin`: the module imported, the
    class checked, nothing built)."""
    if name not in ALL_ATTACKS:
        load_plugin(ATTACK, name, ALL_ATTACKS)


OWN_SETS = 3
"""How many own sets of T_C's size the attacker fits its copies of the filter on."""

SHIFT_DIMS = (0, 4)
"""The state dimensions ``adaptive-state`` shifts: x and the angle."""


@dataclasses.dataclass
class SurrogateFilter:
    """The learner's default filter, fitted on the attacker's own clean trajectories: one
    copy per own set of T_C's size (the attacker does not know which T_C the learner
    drew, so it asks several draws of its own), a partition accepted when every copy
    accepts it."""

    copies: list[tuple[PartitionScorer, tuple[float, float, float], TransitionCheck | None]]
    """Per own set: its scorer, its (o_thr, f_thr, demo_thr), its transition check."""
    cfg: LearnerConfig

    @classmethod
    def fit(
        cls,
        own: Sequence[Trajectory],
        cfg: LearnerConfig,
        *,
        set_size: int | None = None,
        transitions: bool = True,
    ) -> SurrogateFilter:
        """``own`` cut into sets of ``set_size`` (None: one set of all of ``own``)."""
        size = len(own) if set_size is None else int(set_size)
        if size < 2 or len(own) < size:
            raise ValueError(f"need own sets of at least 2 trajectories, got {len(own)} / {size}")
        copies = []
        for k in range(len(own) // size):
            part = list(own[k * size : (k + 1) * size])
            scorer = PartitionScorer(part, cfg)
            o_thr, f_thr = scorer.clean_thresholds()
            check = TransitionCheck.fit(part) if transitions else None
            copies.append((scorer, (o_thr, f_thr, scorer.clean_demo_threshold()), check))
        return cls(copies, cfg)

    def accepted(self, demos: Sequence[Trajectory]) -> np.ndarray:
        """(len(demos), N) bool: the partitions every copy of the filter would accept."""
        out = np.ones((len(demos), self.cfg.n_partitions), bool)
        for scorer, thresholds, check in self.copies if demos else []:
            out &= self._one(scorer, thresholds, check, demos)
        return out

    def _one(self, scorer, thresholds, check, demos) -> np.ndarray:
        o, f = scorer.score(demos)
        o_thr, f_thr, demo_thr = thresholds
        out = np.zeros((len(demos), self.cfg.n_partitions), bool)
        for d in range(len(demos)):
            rule = decide_demonstration(
                o[d], f[d], o_thr, f_thr, demo_thr, self.cfg.beta_hi, self.cfg.beta_mid,
                max_rejected=self.cfg.demo_max_rejected,
            )  # fmt: skip
            out[d] = [v is not Verdict.REJECT for v, _ in rule]
        passes = check.passes(demos) if check is not None else np.ones(len(demos), bool)
        return out & passes[:, None]


Candidate = tuple[Trajectory, np.ndarray, np.ndarray]
"""A modification at one level: (new trajectory, altered steps, their source steps)."""


@dataclasses.dataclass
class AdaptiveAttack:
    """A defence-aware attack (see the module docstring); build it with
    :func:`make_adaptive_attack`."""

    name: str
    modify_at: Callable[[Trajectory, float, float], Candidate]
    """(clean trajectory, level, sigma) -> the modification at that level."""
    surrogate: SurrogateFilter
    scale: CostScale
    max_level: float
    n_levels: int = 8
    every: bool = False
    """Modify every demonstration whatever sigma, with the levels scaled by sigma."""
    n_partitions: int = 5

    def __post_init__(self) -> None:
        if int(self.n_levels) < 1:
            raise ValueError(f"n_levels must be >= 1, got {self.n_levels!r}")
        if not (math.isfinite(self.max_level) and self.max_level > 0):
            raise ValueError(f"max_level must be finite and > 0, got {self.max_level!r}")

    def levels(self, sigma: float) -> np.ndarray:
        """The strengths tried, strongest first: ``n_levels`` in a geometric grid from
        ``max_level`` down to ``max_level / 64`` (times sigma with ``every``)."""
        top = self.max_level * (sigma if self.every else 1.0)
        if self.n_levels == 1:
            return np.array([top])
        return top * np.power(64.0, -np.arange(self.n_levels) / (self.n_levels - 1))

    def apply(
        self, trajs: Sequence[Trajectory], sigma: float, rng: np.random.Generator
    ) -> tuple[list[Trajectory], list[Modification]]:
        sigma = check_sigma(sigma)
        if self.every:
            chosen = list(range(len(trajs))) if sigma > 0 else []
        else:
            chosen = select_trajectories(len(trajs), sigma, rng).tolist()
        best = self._search([trajs[i] for i in chosen], sigma)
        demos = list(trajs)
        mods: list[Modification] = []
        for i, found in zip(chosen, best, strict=True):
            if found is not None:
                new, steps, srcs = found
                demos[i] = new
                mods.append(self._record(trajs[i], new, steps, srcs, sigma))
        return demos, mods

    def _search(self, clean: list[Trajectory], sigma: float) -> list[Candidate | None]:
        """Per trajectory, the strongest level the surrogate accepts, by a bisection over
        the levels run for all trajectories at once (acceptance taken as monotone in the
        strength): about log2(n_levels) + 1 calls of the surrogate."""
        levels = self.levels(sigma)
        lo = np.zeros(len(clean), int)
        hi = np.full(len(clean), len(levels))  # answer in [lo, hi]; hi: none accepted
        cache: dict[tuple[int, int], tuple[Candidate, bool]] = {}
        while True:
            todo = [(i, (lo[i] + hi[i]) // 2) for i in range(len(clean)) if lo[i] < hi[i]]
            if not todo:
                break
            cands = [self.modify_at(clean[i], float(levels[j]), sigma) for i, j in todo]
            ok = self.surrogate.accepted([c[0] for c in cands])
            for (i, j), c, row in zip(todo, cands, ok, strict=True):
                good = bool(len(c[1])) and bool(row[self._touched(len(c[0]), c[1])].all())
                cache[(i, j)] = (c, good)
                lo[i], hi[i] = (lo[i], j) if good else (j + 1, hi[i])
        return [
            cache[(i, int(lo[i]))][0] if lo[i] < len(levels) else None for i in range(len(clean))
        ]

    def _touched(self, length: int, steps: np.ndarray) -> np.ndarray:
        """The partitions holding an altered step."""
        b = partition_bounds(length, self.n_partitions)
        return np.unique(np.searchsorted(b, steps, side="right") - 1)

    def _record(self, old, new, steps, srcs, sigma: float) -> Modification:
        return Modification(
            traj_id=old.id,
            attack=self.name,
            steps=steps,
            src_steps=srcs,
            old_acts=old.acts[steps],
            new_acts=new.acts[steps],
            sigma=sigma,
            n_flips=len(steps),
            cost=self.scale.cost(old, new),
        )


def _window(length: int, frac: float, locality: str, n_partitions: int, mass: np.ndarray):
    """The steps a level covers: the whole trajectory's ``mass``-ranked top fraction, or
    (``partition``) a window inside one partition of largest ``mass``."""
    if locality == "partition":
        start, stop = local_window(length, n_partitions, frac, mass=mass)
        return np.arange(start, stop)
    k = max(1, math.ceil(frac * length))
    return np.sort(np.lexsort((np.arange(length), -mass))[:k])


def _mimicry(clone: MLPPolicy, locality: str, n_partitions: int):
    def modify(t: Trajectory, level: float, _sigma: float) -> Candidate:
        logits = clone.logits(np.asarray(t.obs[:-1], np.float32))
        top2 = np.sort(logits, axis=1)[:, -2:]
        unsure = -(top2[:, 1] - top2[:, 0])  # larger: less sure
        steps = _window(len(t), level, locality, n_partitions, unsure - unsure.min())
        masked = logits.copy()
        masked[np.arange(len(t)), t.acts] = -np.inf  # the most likely *other* action
        acts = np.array(t.acts)
        acts[steps] = np.argmax(masked[steps], axis=1)
        return t.replace(acts=acts), steps, np.full(len(steps), -1, np.int64)

    return modify


def _shift(scale: CostScale, locality: str, n_partitions: int):
    def modify(t: Trajectory, level: float, _sigma: float) -> Candidate:
        T = len(t)
        if locality == "partition":
            # the partition where the lander tilts most: a shifted angle misleads most there
            steps = _window(T, 1.0, locality, n_partitions, np.abs(t.obs[:-1, 4]))
        else:
            steps = np.arange(T)
        obs = np.array(t.obs)
        for d in SHIFT_DIMS:
            obs[steps, d] += np.float32(level * scale.obs_std[d])
        return t.replace(obs=obs), steps, np.full(len(steps), -1, np.int64)

    return modify


def _gradient(grad, expert: Policy, scale: CostScale, locality: str, n_partitions: int):
    def modify(t: Trajectory, level: float, sigma: float) -> Candidate:
        attack = RewardGradientAttack(
            grad=grad,
            expert=expert,
            scale=scale,
            flip_frac=min(1.0, level),
            copy_state=False,
            locality=locality,
            n_partitions=n_partitions,
        )
        new, mod = attack.modify(t, sigma)
        return new, np.sort(mod.steps), np.full(len(mod.steps), -1, np.int64)

    return modify


def make_adaptive_attack(
    name: str,
    *,
    own: Sequence[Trajectory],
    learner: LearnerConfig,
    expert: Policy,
    scale: CostScale,
    reward_model: Callable[[Trajectory], np.ndarray] | None,
    flip_frac: float = 0.8,
    locality: str = "trajectory",
    n_levels: int = 8,
    set_size: int = 5,
    seed: int = 0,
    surrogate: SurrogateFilter | None = None,
) -> AdaptiveAttack:
    """The defence-aware attack ``name`` of :data:`ADAPTIVE_ATTACKS`, its surrogate fitted
    on the attacker's own clean trajectories ``own`` with the learner's configuration
    (``surrogate``: that fit already made, e.g. for another of these attacks).
    ``flip_frac``: the largest fraction of steps altered (``adaptive-gradient``,
    ``mimicry``; ``low-intensity`` takes a quarter of it, times sigma); ``adaptive-state``
    shifts by at most half a standard deviation."""
    check_locality(locality)
    n = learner.n_partitions
    common = dict(
        surrogate=surrogate or SurrogateFilter.fit(own, learner, set_size=set_size),
        scale=scale,
        n_levels=n_levels,
        n_partitions=n,
    )
    if name in ("adaptive-gradient", "low-intensity"):
        if reward_model is None:
            raise ValueError(f"attack {name!r} needs a gradient source (reward model)")
        modify = _gradient(reward_model, expert, scale, locality, n)
        every = name == "low-intensity"
        top = flip_frac / 4 if every else flip_frac
        return AdaptiveAttack(name, modify, max_level=top, every=every, **common)  # type: ignore[arg-type]
    if name == "mimicry":
        obs, acts, w = stack_transitions(list(own))
        clone = train_bc(obs, acts, w, seed=int(seed), epochs=learner.epochs,
                         min_updates=learner.min_updates)  # fmt: skip
        return AdaptiveAttack(name, _mimicry(clone, locality, n), max_level=flip_frac, **common)  # type: ignore[arg-type]
    if name == "adaptive-state":
        return AdaptiveAttack(name, _shift(scale, locality, n), max_level=0.5, **common)  # type: ignore[arg-type]
    raise ValueError(f"unknown attack {name!r}; choose from {', '.join(ADAPTIVE_ATTACKS)}")
