"""The sweep's points: the jobs and fits it runs, and what is kept of each point's results."""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Collection, Sequence

from components.detection import Confusion
from components.learner_config import LearnerConfig
from components.referee import oracle_decisions, partition_modified
from components.repair import repair_decisions
from components.scoring import PartitionScorer, decide
from components.transitions import TransitionCheck
from components.types import EvalStats, Modification, PartitionDecision
from harness.sweep.config import SweepConfig
from harness.sweep.recording import KeptPoint, point_match_id
from harness.sweep.records import (
    AttackedPoint,
    FitTask,
    Job,
    LearnerResult,
    PointKey,
    PointResult,
    SweepFit,
)
from harness.sweep.results import Detection

__all__ = [
    "compact",
    "detection_of",
    "first_points",
    "kept_results",
    "learner_fits",
    "match_of",
    "point_entropy",
    "point_jobs",
]


def point_entropy(key: PointKey) -> list[int]:
    """Seed of the attack's draws at one point: a function of (seed, sigma, attack) only."""
    tag = int.from_bytes(hashlib.sha256(key.attack.encode()).digest()[:4], "little")
    return [int(key.seed), round(key.sigma * 10_000), tag]


def match_of(key: PointKey) -> str:
    """The recording's match id of the point."""
    return point_match_id(key.seed, key.attack, key.sigma)


def point_jobs(cfg: SweepConfig) -> list[Job]:
    """Every point of the sweep, in the order of its outputs: per seed and sigma, the run's
    attack with every learner variant, then (sigma > 0) each other cost attack with the
    no-defence learner (with ``every_attack``, with every learner variant)."""
    others = tuple(cfg.learners) if cfg.every_attack else ("no-defence",)
    jobs = []
    for seed in cfg.seeds:
        for sigma in cfg.sigmas:
            jobs.append(Job(PointKey(seed, sigma, cfg.attack), tuple(cfg.learners)))
            if sigma > 0:
                for a in dict.fromkeys(cfg.cost_attacks):
                    if a != cfg.attack:
                        jobs.append(Job(PointKey(seed, sigma, a), others))
    return jobs


def first_points(jobs: Sequence[Job], kept: Collection[int] = ()) -> dict[int, PointKey]:
    """Seed -> its first point with a ``trusted-only`` learner, where that learner is trained
    (it ignores the demonstrations: one fit per seed, its result repeated at every point);
    none for the seeds of ``kept`` (whose result an interrupted run recorded)."""
    first: dict[int, PointKey] = {}
    for job in jobs:
        if "trusted-only" in job.learners and job.seed not in kept:
            first.setdefault(job.seed, job.key)
    return first


def learner_fits(jobs: Sequence[Job], kept: Collection[int] = ()) -> list[FitTask]:
    """The learner fits the sweep runs: every variant of every point, but ``trusted-only``
    once per seed (at its :func:`first_points`; never for a seed of ``kept``)."""
    first = first_points(jobs, kept)
    return [
        FitTask(job.key, name)
        for job in jobs
        for name in job.learners
        if name != "trusted-only" or first.get(job.seed) == job.key
    ]


def detection_of(decisions: Sequence[PartitionDecision], mods: Sequence[Modification]) -> Detection:
    """Modified/clean partitions vs rejected/accepted, from the ground truth (referee side),
    and the partition repair: the clean partitions of modified demonstrations
    (``clean_of_modified``) and how many of them were kept (``repaired``); the modified
    demonstrations and how many of them had a modified partition accepted."""
    modified = partition_modified(decisions, mods)
    c = Confusion.of(modified, [not d.accepted for d in decisions])
    attacked = {m.traj_id for m in mods}
    of_attacked = [
        d.accepted
        for d, m in zip(decisions, modified, strict=True)
        if not m and d.traj_id in attacked
    ]
    # a modified demonstration is accepted when one of its modified partitions is (the
    # learner then learns from poisoned steps), as the game's referee counts it
    let_in = {d.traj_id for d, m in zip(decisions, modified, strict=True) if m and d.accepted}
    return Detection.of_counts(
        tp=c.modified_rejected,
        fp=c.clean_rejected,
        fn=c.modified_accepted,
        tn=c.clean_accepted,
        clean_of_modified=len(of_attacked),
        repaired=int(sum(of_attacked)),
        modified_demos=len(attacked),
        modified_demos_accepted=len(let_in & attacked),
    )


def compact(key: PointKey, point: AttackedPoint, fits: Sequence[SweepFit]) -> PointResult:
    """What the outputs need of a point, once it is recorded: its demonstrations, episodes
    and decisions are dropped (memory stays bounded by the points in progress)."""
    mods = point.mods
    return PointResult(
        key=key,
        cost_per_demo=float(sum(m.cost for m in mods) / len(point.demos)),
        n_modified=len(mods),
        results=tuple(
            LearnerResult(
                learner=f.learner,
                stats=f.stats,
                seconds=f.seconds,
                detection=detection_of(f.decisions, mods) if f.decisions else None,
            )
            for f in fits
        ),
    )


def kept_results(
    kp: KeptPoint, lcfg: LearnerConfig, scorers: dict[int, PartitionScorer] | None = None
) -> list[SweepFit]:
    """The results of a point read back from an interrupted sweep's recording (its
    timings are not recorded: 0). ``scorers``: the scorer of each seed's recorded T_C,
    built on first use and kept there for the seed's other points."""
    out = []
    for name in kp.learners:
        eps = kp.episodes[name]
        stats = EvalStats.from_returns(
            [e.ret for e in eps], [e.seed for e in eps], [e.length for e in eps]
        )
        out.append(
            SweepFit(
                learner=name,
                stats=stats,
                episodes=tuple(eps),
                decisions=tuple(_kept_decisions(kp, name, lcfg, scorers)),
                seconds=0.0,
            )
        )
    return out


def _kept_decisions(
    kp: KeptPoint, name: str, lcfg: LearnerConfig, scorers: dict[int, PartitionScorer] | None
) -> list[PartitionDecision]:
    """The decisions of the variant ``name`` at a point read back from a recording."""
    if name == "defended":
        return kp.decisions
    if name == "partition-rule":  # the recorded scores under the rule alone
        return [
            dataclasses.replace(d, verdict=v, beta=b)
            for d in kp.decisions
            for v, b in [
                decide(d.occupancy, d.frechet, d.o_thr, d.f_thr, lcfg.beta_hi, lcfg.beta_mid)
            ]
        ]
    if name == "robust" and "defended" in kp.learners:  # defended's, then the check
        return TransitionCheck.fit(kp.trusted).apply(kp.demos, kp.decisions)
    if name == "robust":  # the refereed decisions are its own
        return kp.decisions
    if name == "guarded":  # its fit's (the held-out check's outcome): as recorded,
        # under its name, or unnamed where it was the point's refereed learner
        return kp.named.get(name, kp.decisions)
    if name == "oracle":  # the referee's, from the ground truth, as when it ran
        return oracle_decisions(kp.demos, kp.mods, lcfg)
    if name == "repair":  # decided again from the recorded T_C (a function of the data)
        scorers = {} if scorers is None else scorers
        if kp.seed not in scorers:
            scorers[kp.seed] = PartitionScorer(kp.trusted, lcfg)
        decisions, _ = repair_decisions(kp.demos, scorers[kp.seed], lcfg, seed=kp.seed)
        return decisions
    return []
