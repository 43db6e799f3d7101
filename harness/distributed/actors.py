"""Ray actors that play a run: the adversarial expert and the learner (Algorithm 1).

- :class:`ExpertActor` holds the clean pool and plays the adversary; it answers DAgger
  label queries (lying on a fraction sigma of them when it attacks).
- :class:`LearnerActor` holds the trusted clean set and the per-partition policies and runs
  Algorithm 1. It receives demonstrations only, never a :class:`Modification`.

The evaluators are in :mod:`harness.distributed.evaluators`, the recorder in :mod:`harness.distributed.recorder`.
A match holds one expert and one learner actor while it runs. Actors are pooled in
"slots" (one per match in flight) and reset with ``setup(seed)`` when a new match takes
the slot, so worker processes start once per slot, not once per match, and memory stays
bounded. Both are built from an :class:`~components.actor_records.ActorConfig`.
All randomness is derived from (match seed, round), so results do not depend on where or
in which order the actors run.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Sequence
from typing import Any, TypedDict

import numpy as np
import ray

from components.actor_records import ActorConfig, LearnerFit, LearnerRound, PlayedRound, RoundData
from components.certified import fit_partition_aggregation
from components.experts import load_actor_expert
from components.guard import split_trusted
from components.learner import DefendedLearner
from components.plugins import DefenceContext, build_defence, check_fit
from components.policies import PolicyWeights, stack_transitions
from components.repair import repair_decisions
from components.training import train_bc
from components.types import Trajectory
from harness.distributed.actor_data import (
    CERTIFIED_K,
    attacker_set,
    clean_pool,
    fitted_attack,
    guarded_fit,
    probe_arms,
    robust_decisions,
    trusted_agreement,
    trusted_set,
)
from harness.distributed.workers import one_thread

__all__ = [
    "CERTIFIED_K",
    "ExpertActor",
    "LearnerActor",
    "attacker_set",
    "clean_pool",
    "fitted_attack",
    "init_ray",
    "probe_arms",
    "robust_decisions",
    "trusted_agreement",
    "trusted_set",
]


_Fresh = tuple[Sequence[Trajectory], DefendedLearner, tuple[float, float]]
"""A seed's trusted set T_C, its fresh learner and T_C's default thresholds."""
_Guard = tuple[DefendedLearner, tuple[list[Trajectory], list[Trajectory]]]
"""A seed's guard: the fresh learner on T_C's fit part, and T_C's split (fit, held out)."""


class _InitOptions(TypedDict):
    """The ``ray.init`` options of every Ray instance this package starts or joins."""

    include_dashboard: bool
    log_to_driver: bool
    configure_logging: bool
    logging_level: int


def init_ray(address: str = "", num_cpus: int | None = None) -> bool:
    """Join ``address`` / ``RAY_ADDRESS`` or start a local instance of ``num_cpus`` CPUs
    (None: all) bound to 127.0.0.1; nothing if Ray is already up.

    Returns True when this call started Ray (and so should shut it down)."""
    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS", "")
    common: _InitOptions = {
        "include_dashboard": False,
        "log_to_driver": False,
        "configure_logging": True,
        "logging_level": logging.WARNING,
    }
    if address:
        ray.init(address=address, **common)
    else:
        ray.init(num_cpus=num_cpus, address="local", _node_ip_address="127.0.0.1", **common)
    return True


@ray.remote(num_cpus=0)
class ExpertActor:
    """The adversarial expert of one match."""

    def __init__(self, cfg: ActorConfig) -> None:
        one_thread()
        self.cfg = cfg
        self.expert = load_actor_expert(cfg.expert, cfg.trusted_dataset)
        self.by_seed: dict[int, tuple[Any, Any, Any, dict[str, Any]]] = {}
        self.surrogates: dict[int, dict[str, Any]] = {}
        """Per seed: the defence-aware attacker's own set and surrogate filter."""

    def setup(self, seed: int) -> str:
        """Start a new match: the clean pool of ``seed`` and the attack fitted on it (built
        once per seed and actor, then reused: they depend on the seed alone)."""
        cfg = self.cfg
        self.seed = int(seed)
        if self.seed not in self.by_seed:
            self.by_seed[self.seed] = (*clean_pool(self.expert, self.seed, cfg), {})
        self.pool, self.model, self.scale, self.attacks = self.by_seed[self.seed]
        self.attack = self._attack(cfg.attack)
        return ray.get_runtime_context().get_node_id()

    def _attack(self, name: str | None):
        name = name or self.cfg.attack
        if name not in self.attacks:
            self.attacks[name] = fitted_attack(
                name,
                self.expert,
                self.model,
                self.scale,
                self.cfg,
                self.seed,
                self.surrogates.setdefault(self.seed, {}),  # the seed's surrogate, once
            )
        return self.attacks[name]

    def pool_trajectories(self):
        return self.pool

    def probe(
        self,
        arms: Sequence[tuple[float, str | None]],
        n_episodes: int,
        env_id: str,
        learner: str = "bc",
        n_demos: int = 0,
        ready: Any = None,
    ) -> list[float]:
        """The surrogate rewards of the best-response expert's ``arms`` on this seed
        (:func:`probe_arms`; an arm's attack None is the run's). ``learner``: ``bc``, or
        ``algorithm-1`` on the first of the attacker's own clean sets of T_C's size
        (:func:`harness.seeds.attacker_seeds`). ``n_demos``: the surrogate learns from the
        first ``n_demos`` trajectories the expert sends (those of round 0 and on, see
        :meth:`batch`); 0: the whole pool."""
        surrogate = None
        if learner == "algorithm-1":
            own = attacker_set(self.expert, self.seed, self.cfg.n_trusted)
            surrogate = DefendedLearner(own, self.cfg.learner, seed=self.seed)
        pool = self.pool
        if n_demos:
            pool = [pool[i] for i in np.sort(self._order()[: int(n_demos)])]
        return probe_arms(
            pool, self._attack, arms, self.seed, self.cfg, n_episodes, env_id, surrogate
        )

    def _order(self) -> np.ndarray:
        """The order in which the pool's trajectories are sent, drawn from the seed."""
        return np.random.default_rng([self.seed, 0, 3]).permutation(len(self.pool))

    def batch(self, round: int, sigma: float, attack: str | None = None, ready: Any = None):
        """Demonstrations of one round (the fraction sigma modified by ``attack``, None: the
        run's) and the ground truth.

        Round r sends the pool trajectories at positions ``r * n .. (r + 1) * n - 1`` (mod
        the pool size) of a permutation drawn from the seed, so no demonstration is sent
        twice while the pool lasts. Called with ``num_returns=2`` so that the two results
        are separate objects: the demonstrations go to the learner, the modifications only
        to the referee and the recorder. ``ready`` is the result of :meth:`setup`, passed so
        that an error there (e.g. a bad model file) is raised here too.
        """
        n = self.cfg.n_demos
        order = self._order()
        pick = np.sort(order[(int(round) * n + np.arange(n)) % len(self.pool)])
        chosen = [self.pool[i] for i in pick]
        rng = np.random.default_rng([self.seed, int(round), 1])
        demos, mods = self._attack(attack).apply(chosen, sigma, rng)
        return demos, mods

    def attacked(self, sigma: float, attack: str, entropy: list[int], ready: Any = None):
        """A sweep point: the whole clean pool, the fraction sigma modified by ``attack``
        (its draws seeded by ``entropy``). Called with ``num_returns=2`` like :meth:`batch`:
        (demonstrations, modifications)."""
        return self._attack(attack).apply(self.pool, sigma, np.random.default_rng(entropy))

    def label(self, visits, sigma: float, round: int, attack: str | None = None, ready: Any = None):
        """DAgger labels of the learner's rollouts ``visits``: every visited state labelled
        with the expert's action, then the fraction sigma of the labelled rollouts modified
        by ``attack`` (the run's when None), exactly as demonstrations are. Called with
        ``num_returns=2``: (labelled rollouts, modifications), the second for the referee
        and the recorder only."""
        labelled = [
            t.replace(acts=np.asarray(self.expert.predict(t.obs[:-1]), np.int64)) for t in visits
        ]
        rng = np.random.default_rng([self.seed, int(round), 2])
        return self._attack(attack).apply(labelled, sigma, rng)


@ray.remote(num_cpus=1)
class LearnerActor:
    """The learner of one match: Algorithm 1 over the rounds of the game."""

    def __init__(self, cfg: ActorConfig) -> None:
        one_thread()
        self.cfg = cfg
        self.seed: int | None = None
        # the current seed's T_C, learner and T_C's default thresholds (set by setup, dropped
        # by forget): see _state
        self.trusted: Sequence[Trajectory] | None
        self.learner: DefendedLearner | None
        self.base: tuple[float, float] | None
        # seed -> (trusted set, fresh learner, default thresholds)
        self.fresh: dict[int, _Fresh] = {}
        self.base_agreement: dict[int, float] = {}  # seed -> its T_C policy's agreement with T_C
        self.guard: dict[int, _Guard] = {}  # seed -> (fresh learner on T_C's fit part, split)

    def setup(self, seed: int) -> str:
        """Start a new match: the trusted set of ``seed`` and fresh per-partition policies
        (built once per seed and actor and cloned: a fresh learner depends on the seed alone)."""
        self.learner = self._fresh(int(seed)).clone()
        return ray.get_runtime_context().get_node_id()

    def _build(self, seed: int) -> _Fresh:
        cfg = self.cfg
        self.seed = int(seed)
        trusted = trusted_set(
            load_actor_expert(cfg.expert, cfg.trusted_dataset), self.seed, cfg.n_trusted
        )
        self.trusted = trusted
        self.learner = DefendedLearner(trusted, cfg.learner, seed=self.seed)
        self.base = self.learner.default_thresholds()
        return self.trusted, self.learner, self.base

    def _state(self) -> tuple[int, DefendedLearner, Sequence[Trajectory], tuple[float, float]]:
        """The current seed, its match's learner, T_C and T_C's default thresholds (set by
        :meth:`setup`, dropped by :meth:`forget`)."""
        if self.seed is None or self.learner is None or self.trusted is None or self.base is None:
            raise RuntimeError("no seed is set up: call setup(seed) first")
        return self.seed, self.learner, self.trusted, self.base

    def base_weights(self, ready: Any = None) -> PolicyWeights:
        """The trusted-only policy (T_C alone) of the current match's seed, as weights."""
        return self.fresh[self._state()[0]][1].policy.weights()

    def weights(self, ready: Any = None) -> PolicyWeights:
        """The current chained policy, as weights (a final evaluation after a restore)."""
        return self._state()[1].policy.weights()

    def rollouts(self, round: int, n: int, ready: Any = None):
        """DAgger: ``n`` episodes of the current policy (states for the expert to label)."""
        return self._state()[1].rollouts(round, n)

    def thresholds_of(self, o_scale: float, f_scale: float) -> tuple[float, float, float]:
        """(o_thr, f_thr, demo_thr) of a learner move: each scale times its clean default
        from T_C; the demonstration-level threshold follows ``o_scale`` (the same statistic,
        averaged over a demonstration). An infinite scale disables the test."""
        _, learner, _, base = self._state()
        demo = learner.default_demo_threshold()
        o_thr = math.inf if math.isinf(o_scale) else o_scale * base[0]
        f_thr = math.inf if math.isinf(f_scale) else f_scale * base[1]
        demo_thr = math.inf if math.isinf(o_scale) or math.isinf(demo) else o_scale * demo
        return o_thr, f_thr, demo_thr

    def trusted_set(self):
        return self.trusted

    def restore(self, rounds: Sequence[PlayedRound]) -> int:
        """Re-learn the state after completed rounds, in order (kept by the driver, or read
        back from the recording on ``--resume``)."""
        learner = self._state()[1]
        if learner.cfg.memory == "redecide":
            data = [
                RoundData(r.round, r.demos, *self.thresholds_of(r.o_scale, r.f_scale))
                for r in rounds
            ]
            learner.restore(data)
        else:
            learner.restore([(list(r.demos), list(r.decisions)) for r in rounds])
        return len(rounds)

    def sweep_fit(
        self, seed: int, name: str, demos, decisions=None, ready: Any = None
    ) -> LearnerFit:
        """One learner variant of a sweep point, each trained from a fresh learner of
        ``seed`` (built once per seed and cloned, so the result does not depend on what the
        actor did before): ``no-defence`` (BC on every demonstration), ``trusted-only``
        (T_C alone), ``defended`` (Algorithm 1 with its default thresholds and the
        demonstration-level check), ``partition-rule`` (the same without that check: Algorithm
        1's per-partition rule alone), ``repair`` (partitions kept by their disagreement with
        a policy cloned from the demonstrations themselves: :mod:`components.repair`),
        ``guarded`` (``robust`` kept only where it passes the held-out check of
        :mod:`components.guard`, else T_C alone) or ``oracle`` (``decisions`` made by the
        referee from the ground truth).
        """
        t0 = time.perf_counter()
        seed = int(seed)
        if name == "no-defence":  # needs no trusted set
            obs, acts, w = stack_transitions(demos)
            policy = train_bc(
                obs,
                acts,
                w,
                seed=seed,
                epochs=self.cfg.learner.epochs,
                min_updates=self.cfg.learner.min_updates,
            )
            decisions = []
        elif name == "trusted-only":
            policy, decisions = self._fresh(seed).policy, []
        elif name == "defended":
            policy, decisions = self._fresh(seed).clone().fit(demos)
        elif name == "robust":  # defended, then the transition check on every demonstration
            fresh = self._fresh(seed)
            decisions = robust_decisions(fresh, self.trusted, demos)
            policy = fresh.clone().update(demos, decisions)
        elif name == "guarded":  # robust, kept only if it passes the held-out check
            fresh = self._fresh(seed)
            small, split = self._guard(seed)
            policy, decisions, _ = guarded_fit(fresh, self.trusted, demos, small, split)
        elif name == "certified":  # partition aggregation: no trusted set, no decisions
            policy = fit_partition_aggregation(
                demos,
                CERTIFIED_K,
                seed=seed,
                epochs=self.cfg.learner.epochs,
                min_updates=self.cfg.learner.min_updates,
                hidden=self.cfg.learner.hidden,
            )
            decisions = []
        elif name == "partition-rule":  # the same thresholds, no demonstration-level check
            fresh = self._fresh(seed)
            # explicit thresholds alone: no demonstration-level check (threshold or count)
            policy, decisions = fresh.clone().fit(demos, *fresh.default_thresholds())
        elif name == "repair":  # partition repair by disagreement with the demonstrations' own BC
            fresh = self._fresh(seed)
            decisions, _ = repair_decisions(demos, fresh.scorer, fresh.cfg, seed=seed)
            policy = fresh.clone().update(demos, decisions)
        elif name == "oracle":
            if decisions is None:
                raise ValueError("the oracle needs the referee's decisions")
            policy = self._fresh(seed).clone().update(demos, decisions)
        else:  # a plug-in defence: components.plugins
            return self._plugin_fit(seed, name, demos, t0)
        return LearnerFit(
            weights=policy.weights(), decisions=tuple(decisions), seconds=time.perf_counter() - t0
        )

    def _plugin_fit(self, seed: int, name: str, demos, t0: float) -> LearnerFit:
        """The plug-in defence ``name`` (:class:`components.plugins.Defence`, imported here
        by name) fitted on the seed's T_C and ``demos``, its draws from ``(seed, 0, 5)``."""
        self._fresh(seed)  # T_C of seed, as the other variants see it
        trusted = list(self.trusted or ())
        defence = build_defence(DefenceContext(name, seed, self.cfg.learner))
        fitted = defence.fit(trusted, list(demos), np.random.default_rng([seed, 0, 5]))
        weights, decisions = check_fit(name, fitted)
        return LearnerFit(weights=weights, decisions=decisions, seconds=time.perf_counter() - t0)

    def sweep_trusted(self, seed: int):
        """The trusted set T_C of ``seed`` (for the recording)."""
        self._fresh(int(seed))
        return self.trusted

    def forget(self, seed: int) -> None:
        """Drop the fresh learner of ``seed`` (a sweep that is done with the seed: what the
        actor holds does not grow with the seeds)."""
        self.fresh.pop(int(seed), None)
        self.guard.pop(int(seed), None)
        if self.seed == int(seed):
            self.learner = self.trusted = self.base = None
            self.seed = None

    def _guard(self, seed: int) -> _Guard:
        """The guard's fresh learner of ``seed``, fitted on T_C without its held-out part,
        and T_C's split (built on first use, then kept)."""
        if seed not in self.guard:
            fresh = self._fresh(seed)
            split = split_trusted(self.fresh[seed][0])  # T_C of seed, as _fresh just set it
            self.guard[seed] = (DefendedLearner(split[0], fresh.cfg, seed=seed), split)
        return self.guard[seed]

    def _fresh(self, seed: int) -> DefendedLearner:
        """The fresh learner of ``seed`` (built on first use, then kept)."""
        if seed not in self.fresh:
            self.fresh[seed] = self._build(seed)
        self.trusted, fresh, self.base = self.fresh[seed]
        self.learner, self.seed = fresh, seed
        return fresh

    def play(
        self,
        round: int,
        demos,
        labelled,
        o_scale: float,
        f_scale: float,
        match: str,
        ready: Any = None,
    ) -> tuple[LearnerRound, PolicyWeights]:
        """Filter and learn from one round's demonstrations and DAgger-labelled rollouts
        (``labelled``, None without DAgger; ``ready``: the result of :meth:`setup` /
        :meth:`restore`, so that their errors are raised here too).

        Returns (result, weights): a :class:`~components.actor_records.LearnerRound` (decisions,
        thresholds, what happened to earlier data) and the chained policy's weights
        (:class:`~components.chained_policy.ChainedWeights`, for the evaluators). Called with
        ``num_returns=2``.
        """
        o_thr, f_thr, demo_thr = self.thresholds_of(o_scale, f_scale)
        _, learner, trusted, _ = self._state()
        every = [*demos, *(labelled or [])]
        policy, decisions, stats = learner.play(
            every, o_thr, f_thr, demo_thr, round=round, match=match
        )
        accepted = sum(d.accepted for d in decisions) / max(1, len(decisions))
        result = LearnerRound(
            decisions=tuple(decisions),
            o_thr=o_thr,
            f_thr=f_thr,
            demo_thr=demo_thr,
            accepted_fraction=accepted,
            kept_earlier=stats.kept,
            dropped_earlier=stats.dropped,
            trusted_agreement=trusted_agreement(policy, trusted),
            trusted_base=self._trusted_base(),
        )
        return result, policy.weights()

    def _trusted_base(self) -> float:
        """:func:`trusted_agreement` of the current seed's T_C policy (once per seed)."""
        seed, _, trusted, _ = self._state()
        if seed not in self.base_agreement:
            fresh = self.fresh[seed][1]
            self.base_agreement[seed] = trusted_agreement(fresh.policy, trusted)
        return self.base_agreement[seed]
