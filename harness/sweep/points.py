"""The sweep's points: which fits it runs, and what is kept of each point's results
(the detection counts the referee computes from the ground truth, the rows of sweep.json)."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from components.detection import Confusion
from components.evaluation import iqm, seed_interval
from components.learner_config import LearnerConfig
from components.referee import oracle_decisions, partition_modified
from components.repair import repair_decisions
from components.scoring import PartitionScorer, decide
from components.transitions import TransitionCheck
from components.types import EvalStats
from harness.sweep.config import SweepConfig
from harness.sweep.recording import point_match_id

__all__ = [
    "Job",
    "compact",
    "detection_table",
    "first_points",
    "kept_results",
    "learner_fits",
    "match_of",
    "point_entropy",
    "point_jobs",
    "point_record",
    "seed_tables",
    "worst_tables",
]


def point_entropy(seed: int, sigma: float, attack: str) -> list[int]:
    """Seed of the attack's draws at one point: a function of (seed, sigma, attack) only."""
    tag = int.from_bytes(hashlib.sha256(attack.encode()).digest()[:4], "little")
    return [int(seed), round(sigma * 10_000), tag]


def match_of(key: tuple[int, float, str]) -> str:
    """The recording's match id of the point (seed, sigma, attack)."""
    seed, sigma, attack = key
    return point_match_id(seed, attack, sigma)


Job = tuple[int, float, str, tuple[str, ...]]
"""A sweep point: (seed, sigma, attack, the learner variants trained on it)."""


def point_jobs(cfg: SweepConfig) -> list[Job]:
    """Every point of the sweep, in the order of its outputs: per seed and sigma, the run's
    attack with every learner variant, then (sigma > 0) each other cost attack with the
    no-defence learner (with ``every_attack``, with every learner variant)."""
    others = tuple(cfg.learners) if cfg.every_attack else ("no-defence",)
    jobs = []
    for seed in cfg.seeds:
        for sigma in cfg.sigmas:
            jobs.append((seed, sigma, cfg.attack, tuple(cfg.learners)))
            if sigma > 0:
                for a in dict.fromkeys(cfg.cost_attacks):
                    if a != cfg.attack:
                        jobs.append((seed, sigma, a, others))
    return jobs


def first_points(jobs: list[Job]) -> dict[int, tuple[int, float, str]]:
    """Seed -> its first point, where its ``trusted-only`` learner is trained (that learner
    ignores the demonstrations: one fit per seed, its result repeated at every point)."""
    first: dict[int, tuple[int, float, str]] = {}
    for job in jobs:
        first.setdefault(job[0], job[:3])
    return first


def learner_fits(jobs: list[Job]) -> list[tuple[tuple[int, float, str], str]]:
    """The learner fits the sweep runs, as (point, learner variant): every variant of every
    point, but ``trusted-only`` once per seed."""
    first = first_points(jobs)
    return [
        (job[:3], name)
        for job in jobs
        for name in job[3]
        if name != "trusted-only" or first[job[0]] == job[:3]
    ]


def _confusion(decisions, mods) -> dict[str, int]:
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
    return {
        "modified": c.modified,
        "clean": c.clean,
        "rejected": c.rejected,
        "tp": c.modified_rejected,
        "fp": c.clean_rejected,
        "fn": c.modified_accepted,
        "tn": c.clean_accepted,
        "clean_of_modified": len(of_attacked),
        "repaired": int(sum(of_attacked)),
        "modified_demos": len(attacked),
        "modified_demos_accepted": len(let_in & attacked),
    }


def _rates(c: dict[str, int]) -> dict[str, float]:
    """Precision and recall of the summed counts ``c``; NaN where undefined (sweep.json's form)."""
    conf = Confusion(
        modified_rejected=c["tp"],
        modified_accepted=c["fn"],
        clean_rejected=c["fp"],
        clean_accepted=c["tn"],
    )
    n = c.get("clean_of_modified", 0)
    return {
        **{
            k: float("nan") if v is None else v
            for k, v in (("precision", conf.precision), ("recall", conf.recall))
        },
        "repair": c["repaired"] / n if n else float("nan"),
    }


def detection_table(ordered: list[dict]) -> list[dict]:
    """Per (attack, sigma, learner variant that decides): precision and recall of rejecting
    modified partitions and the repair rate (clean partitions of modified demonstrations
    kept), from the counts of all seeds summed."""
    rows: dict[tuple[str, float, str], dict[str, int]] = {}
    for r in ordered:
        for res in r["results"]:
            if res["confusion"] is None:
                continue
            c = res["confusion"]
            acc = rows.setdefault((r["attack"], r["sigma"], res["learner"]), dict.fromkeys(c, 0))
            for k, v in c.items():
                acc[k] += v
    return [
        {"attack": a, "sigma": s, "learner": name, **c, **_rates(c)}
        for (a, s, name), c in sorted(rows.items())
    ]


def point_record(job_result: dict, res: dict) -> dict:
    st = res["stats"]
    extra = {}
    if res["confusion"] is not None:
        c = res["confusion"]
        extra = {"detection": {**c, **_rates(c)}}
    return {
        "sigma": job_result["sigma"],
        "learner": res["learner"],
        "seed": job_result["seed"],
        "attack": job_result["attack"],
        **st.summary(),
        "cost_per_demo": job_result["cost_per_demo"],
        "n_modified": job_result["n_modified"],
        "seconds": round(res["seconds"], 2),
        **extra,
    }


def compact(seed: int, sigma: float, attack: str, demos, mods, results: list[dict]) -> dict:
    """What the outputs need of a point, once it is recorded: its demonstrations, episodes
    and decisions are dropped (memory stays bounded by the points in progress)."""
    return {
        "seed": seed,
        "sigma": sigma,
        "attack": attack,
        "cost_per_demo": float(sum(m.cost for m in mods) / len(demos)),
        "n_modified": len(mods),
        "results": [
            {
                "learner": r["learner"],
                "stats": r["stats"],
                "seconds": r["seconds"],
                "confusion": _confusion(r["decisions"], mods) if r["decisions"] else None,
            }
            for r in results
        ],
    }


def kept_results(
    kp, lcfg: LearnerConfig, scorers: dict[int, PartitionScorer] | None = None
) -> list[dict]:
    """The results of a point read back from an interrupted sweep's recording (its
    timings are not recorded: 0). ``scorers``: the scorer of each seed's recorded T_C,
    built on first use and kept there for the seed's other points."""
    out = []
    for name in kp.learners:
        eps = kp.episodes[name]
        stats = EvalStats.from_returns(
            [e.ret for e in eps], [e.seed for e in eps], [e.length for e in eps]
        )
        if name == "defended":
            decisions = kp.decisions
        elif name == "partition-rule":  # the recorded scores under the rule alone
            decisions = [
                dataclasses.replace(d, verdict=v, beta=b)
                for d in kp.decisions
                for v, b in [
                    decide(d.occupancy, d.frechet, d.o_thr, d.f_thr, lcfg.beta_hi, lcfg.beta_mid)
                ]
            ]
        elif name == "robust" and "defended" in kp.learners:  # defended's, then the check
            decisions = TransitionCheck.fit(kp.trusted).apply(kp.demos, kp.decisions)
        elif name == "robust":  # the refereed decisions are its own
            decisions = kp.decisions
        elif name == "guarded":  # its fit's (the held-out check's outcome): as recorded,
            # under its name, or unnamed where it was the point's refereed learner
            decisions = kp.named.get(name, kp.decisions)
        elif name == "oracle":  # the referee's, from the ground truth, as when it ran
            decisions = oracle_decisions(kp.demos, kp.mods, lcfg)
        elif name == "repair":  # decided again from the recorded T_C (a function of the data)
            scorers = {} if scorers is None else scorers
            if kp.seed not in scorers:
                scorers[kp.seed] = PartitionScorer(kp.trusted, lcfg)
            decisions, _ = repair_decisions(kp.demos, scorers[kp.seed], lcfg, seed=kp.seed)
        else:
            decisions = []
        out.append(
            {
                "learner": name,
                "stats": stats,
                "episodes": eps,
                "decisions": decisions,
                "seconds": 0.0,
            }
        )
    return out


PAIRS = (
    ("defended", "trusted-only"),
    ("defended", "no-defence"),
    ("robust", "trusted-only"),
    ("robust", "no-defence"),
    ("robust", "defended"),
    ("certified", "trusted-only"),
    ("certified", "no-defence"),
    ("partition-rule", "trusted-only"),
    ("partition-rule", "no-defence"),
    ("repair", "trusted-only"),
    ("repair", "no-defence"),
    ("repair", "defended"),
    ("guarded", "trusted-only"),
    ("guarded", "robust"),
    ("oracle", "defended"),
)
"""The paired comparisons the sweep reports (first minus second, seed by seed)."""


def seed_tables(ordered: list[dict]) -> dict[str, list[dict]]:
    """Statistics over seeds, a seed being one replicate (its own pool, trusted set, learner
    and evaluation episodes): per (attack, sigma, learner) the mean of the seed means with
    the 95% t-interval over seeds and the IQM; per (attack, sigma) and pair of
    :data:`PAIRS` the mean paired difference, seed by seed, with its t-interval."""
    means: dict[tuple[str, float, str], dict[int, float]] = {}
    for r in ordered:
        for res in r["results"]:
            cell = means.setdefault((r["attack"], r["sigma"], res["learner"]), {})
            cell[int(r["seed"])] = float(res["stats"].mean)
    over = []
    for (attack, sigma, name), by_seed in sorted(means.items()):
        v = [by_seed[s] for s in sorted(by_seed)]
        lo, hi = seed_interval(v)
        over.append(
            {
                "attack": attack,
                "sigma": sigma,
                "learner": name,
                "seeds": sorted(by_seed),
                "seed_means": v,
                "mean": float(np.mean(v)),
                "ci95": [lo, hi],
                "iqm": iqm(v),
            }
        )
    paired = []
    for attack, sigma in sorted({(a, s) for a, s, _ in means}):
        for a, b in PAIRS:
            x, y = means.get((attack, sigma, a)), means.get((attack, sigma, b))
            if not x or not y:
                continue
            both = sorted(set(x) & set(y))
            d = [x[s] - y[s] for s in both]
            lo, hi = seed_interval(d)
            paired.append(
                {
                    "attack": attack,
                    "sigma": sigma,
                    "a": a,
                    "b": b,
                    "seeds": both,
                    "differences": d,
                    "mean": float(np.mean(d)),
                    "ci95": [lo, hi],
                }
            )
    return {"over_seeds": over, "paired": paired, **worst_tables(means)}


def worst_tables(means: dict[tuple[str, float, str], dict[int, float]]) -> dict[str, list[dict]]:
    """Each learner's worst case over the attacks it faced, per sigma > 0: per seed the
    lowest of its attack means (and which attack), then the mean and t-interval over seeds;
    and per pair of :data:`PAIRS` the paired difference of the two worst cases, seed by
    seed. Only (sigma, learner) cells that faced more than one attack."""
    by: dict[tuple[float, str], dict[str, dict[int, float]]] = {}
    for (attack, sigma, name), v in means.items():
        if sigma > 0:
            by.setdefault((sigma, name), {})[attack] = v
    worst: dict[tuple[float, str], dict[int, tuple[float, str]]] = {}
    for key, per_attack in by.items():
        if len(per_attack) < 2:
            continue
        seeds = sorted(set.intersection(*(set(v) for v in per_attack.values())))
        worst[key] = {
            s: min((v[s], a) for a, v in sorted(per_attack.items())) for s in seeds
        }  # fmt: skip
    rows = []
    for (sigma, name), w in sorted(worst.items()):
        v = [w[s][0] for s in sorted(w)]
        lo, hi = seed_interval(v)
        rows.append(
            {
                "sigma": sigma,
                "learner": name,
                "seeds": sorted(w),
                "seed_worst": v,
                "worst_attack": [w[s][1] for s in sorted(w)],
                "attacks": sorted(by[(sigma, name)]),
                "mean": float(np.mean(v)),
                "ci95": [lo, hi],
            }
        )
    paired = []
    for sigma in sorted({s for s, _ in worst}):
        for a, b in PAIRS:
            x, y = worst.get((sigma, a)), worst.get((sigma, b))
            if not x or not y:
                continue
            both = sorted(set(x) & set(y))
            d = [x[s][0] - y[s][0] for s in both]
            lo, hi = seed_interval(d)
            paired.append(
                {"sigma": sigma, "a": a, "b": b, "seeds": both, "differences": d,
                 "mean": float(np.mean(d)), "ci95": [lo, hi]}
            )  # fmt: skip
    return {"worst_case": rows, "worst_paired": paired}
