"""What the actors compute from a match seed, as plain functions: the expert's clean pool
and its fitted attacks, the learner's trusted set, the defence-aware attacker's own set,
the best response's probe of its arms, the ``robust`` variant's decisions and the learner's
own check against T_C. :mod:`harness.distributed.actors` hosts them in Ray actors (and re-exports
them); each is a function of its arguments alone, so tests call them directly."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from components.actor_records import ActorConfig
from components.adaptive import ADAPTIVE_ATTACKS, OWN_SETS, SurrogateFilter, make_adaptive_attack
from components.attacks import CostScale, make_attack
from components.env import rollout
from components.experts import dataset_of, generate_trajectories, trusted_source
from components.guard import GuardVerdict, check_held_out, reject_all
from components.learner import DefendedLearner
from components.policies import stack_transitions
from components.reward_grad import RewardModel
from components.training import train_bc
from components.transitions import TransitionCheck
from harness.seeds import attacker_seeds, pool_seeds, probe_seeds, trusted_seeds

__all__ = [
    "CERTIFIED_K",
    "attacker_set",
    "clean_pool",
    "fitted_attack",
    "guarded_fit",
    "probe_arms",
    "robust_decisions",
    "trusted_agreement",
    "trusted_set",
]


def clean_pool(expert, seed: int, cfg: ActorConfig) -> tuple[list[Any], RewardModel, CostScale]:
    """The expert's clean pool of ``seed`` and what its attacks are fitted on: the reward
    model (the gradient of Algorithm 2) and the cost scale. An expert of a Minari dataset
    draws its pool from the dataset's episodes (:meth:`~components.experts.DatasetExpert.pool`)."""
    dataset = dataset_of(expert)
    if dataset is not None:
        pool = dataset.pool(seed, cfg.n_pool)
    else:
        pool = generate_trajectories(expert, pool_seeds(seed, cfg.n_pool))
    return pool, RewardModel.fit(pool, seed=int(seed)), CostScale.fit(pool)


CERTIFIED_K = 10
"""Subsets of the ``certified`` sweep variant (partition aggregation, :mod:`components.certified`)."""


def fitted_attack(
    name: str,
    expert,
    model: RewardModel,
    scale: CostScale,
    cfg: ActorConfig,
    seed: int = 0,
    fitted: dict[str, Any] | None = None,
):
    """The attack ``name`` of a run, fitted on a seed's reward model and cost scale; a
    defence-aware one (:data:`~components.adaptive.ADAPTIVE_ATTACKS`) also on
    :data:`~components.adaptive.OWN_SETS` clean sets of T_C's size of the attacker's own
    (:func:`harness.seeds.attacker_seeds`), with the learner's configuration. ``fitted``:
    where the seed's attacker set and surrogate filter are kept once made (they are the
    same for every defence-aware attack of the seed)."""
    if name in ADAPTIVE_ATTACKS:
        fitted = {} if fitted is None else fitted
        if "own" not in fitted:
            fitted["own"] = attacker_set(expert, int(seed), OWN_SETS * cfg.n_trusted)
            fitted["surrogate"] = SurrogateFilter.fit(
                fitted["own"], cfg.learner, set_size=cfg.n_trusted
            )
        return make_adaptive_attack(
            name,
            own=fitted["own"],
            surrogate=fitted["surrogate"],
            learner=cfg.learner,
            expert=expert,
            scale=scale,
            reward_model=model,
            flip_frac=cfg.flip_frac,
            locality=cfg.locality,
            set_size=cfg.n_trusted,
            seed=int(seed),
        )
    return make_attack(
        name,
        expert=expert,
        scale=scale,
        reward_model=model,
        flip_frac=cfg.flip_frac,
        locality=cfg.locality,
        n_partitions=cfg.learner.n_partitions,
    )


def probe_arms(
    pool: Sequence[Any],
    attack_of: Any,
    arms: Sequence[tuple[float, str | None]],
    seed: int,
    cfg: ActorConfig,
    n_episodes: int,
    env_id: str,
    surrogate: DefendedLearner | None = None,
) -> list[float]:
    """What each arm (sigma, attack) of the best-response expert does to a surrogate of the
    learner, measured before a match: the whole clean ``pool`` modified by the arm (the
    fraction sigma of it, by ``attack_of(name)``), behaviour cloning on all of it with the
    learner's training budget (the learner that accepts everything, once it holds the
    match's data), and the surrogate's mean return over ``n_episodes`` probe episodes (the
    expert's own reset seeds, :func:`harness.seeds.probe_seeds`). A function of the seed and
    the arms alone. ``surrogate``: instead of behaviour cloning, that learner (Algorithm 1
    on a trusted set of the attacker's own) fitted with its default filter."""
    seeds = probe_seeds(int(seed), n_episodes)
    out = []
    for k, (sigma, name) in enumerate(arms):
        demos, _ = attack_of(name).apply(pool, float(sigma), np.random.default_rng([seed, k, 4]))
        if surrogate is not None:
            policy, _ = surrogate.clone().fit(demos)
            eps = rollout(policy, seeds, source="probe", env_id=env_id)
            out.append(float(np.mean([t.ret for t in eps])))
            continue
        obs, acts, w = stack_transitions(demos)
        policy = train_bc(
            obs,
            acts,
            w,
            seed=int(seed),
            epochs=cfg.learner.epochs,
            min_updates=cfg.learner.min_updates,
        )
        eps = rollout(policy, seeds, source="probe", env_id=env_id)
        out.append(float(np.mean([t.ret for t in eps])))
    return out


def robust_decisions(learner: DefendedLearner, trusted, demos) -> list[Any]:
    """The ``robust`` sweep variant's decisions: the defended learner's default ones, then
    every demonstration the transition check (fitted on ``trusted``, T_C) rejects turned
    into REJECT whole (:class:`~components.transitions.TransitionCheck`)."""
    return TransitionCheck.fit(trusted).apply(demos, learner.filter(demos))


def guarded_fit(
    fresh: DefendedLearner, trusted, demos, small: DefendedLearner, split
) -> tuple[Any, list[Any], GuardVerdict | None]:
    """The ``guarded`` sweep variant: ``robust``'s decisions and policy (``fresh``, fitted
    on the whole of ``trusted``) kept only when the same defence fitted on the part of T_C
    not held out (``small``, on ``split``'s first part) passes the held-out check on its
    second part (:func:`components.guard.split_trusted`); else T_C's policy alone, every
    partition rejected. Returns (policy, decisions, verdict); no verdict when ``robust``
    lets nothing in (its policy is then T_C's alone)."""
    decisions = robust_decisions(fresh, trusted, demos)
    if not any(d.accepted for d in decisions):
        return fresh.policy, decisions, None
    fit, held = split
    small_decisions = robust_decisions(small, fit, demos)
    verdict = check_held_out(small.clone().update(demos, small_decisions), small.policy, held)
    if verdict.keep:
        return fresh.clone().update(demos, decisions), decisions, verdict
    return fresh.policy, reject_all(decisions), verdict


def trusted_agreement(policy, trusted: Sequence[Any]) -> float:
    """Share of the steps of ``trusted`` (T_C) on which ``policy`` takes T_C's action: the
    learner's own check of what its accepted data did to it (no ground truth in it)."""
    obs, acts, _ = stack_transitions(list(trusted))
    return float(np.mean(np.asarray(policy.predict(obs)) == acts))


def attacker_set(expert, seed: int, n: int) -> list[Any]:
    """The first ``n`` clean trajectories a defence-aware attacker generates for itself on
    ``seed`` (:func:`harness.seeds.attacker_seeds`; a smaller ``n`` gives a prefix), or
    draws from its Minari dataset."""
    dataset = dataset_of(expert)
    if dataset is not None:
        return dataset.own(seed, n)
    return generate_trajectories(
        expert, attacker_seeds(seed, n), ids=[3_000_000 + i for i in range(n)]
    )


def trusted_set(expert, seed: int, n: int) -> list[Any]:
    """The learner's trusted clean set T_C of ``seed``: ``n`` expert trajectories, or ``n``
    episodes of a Minari dataset (the run's ``trusted_dataset``, or the expert's own)."""
    dataset = trusted_source(expert)
    if dataset is not None:
        return dataset.trusted(seed, n)
    return generate_trajectories(
        expert, trusted_seeds(seed, n), ids=[1_000_000 + i for i in range(n)]
    )
