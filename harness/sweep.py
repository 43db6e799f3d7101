"""``lfd-arena sweep``: the paper's Table 1 (and Figure 3) on LunarLander.

For every seed, a clean pool of expert trajectories (and a small trusted clean set) is
generated; for every sigma the adversary modifies that fraction of the pool, a learner is
trained on the demonstrations, and the learned policy is evaluated on seeded episodes
disjoint from every training seed. The points run on the tournament's actors
(:mod:`harness.actors`: an expert per seed, ``--workers`` learners and as many
evaluators) on a local Ray instance by default, or on the cluster at ``--address``; each
point's result depends only on (seed, sigma, attack, learner), so the output does not
depend on the number of CPUs or the order in which points finish.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any

import ray
from tqdm import tqdm

from components.attacks import ATTACKS, check_sigma
from components.detection import Confusion
from components.evaluation import eval_seeds
from components.experts import load_expert
from components.learner_config import LearnerConfig
from components.referee import oracle_decisions, partition_modified
from components.types import ActorConfig, EvalStats
from harness.actors import ExpertActor, LearnerActor, init_ray
from harness.evaluators import EvaluatorPool
from harness.outputs import prepare_out_dir
from harness.paper import PAPER_SIGMAS
from harness.report import write_sweep_report
from harness.seeds import MAX_SET_SIZE, check_seeds
from harness.sweep_recording import point_match_id, record_sweep
from recordings import write_atomic

__all__ = ["Job", "SweepConfig", "first_points", "learner_fits", "point_jobs", "run_sweep"]

LEARNERS = ("no-defence", "trusted-only", "defended", "oracle")


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """Configuration of a sweep; every field is a command-line option."""

    out: str = "out/sweep"
    """Output directory (sweep.json, report.md, plots, sweep.mcap)."""
    sigmas: tuple[float, ...] = PAPER_SIGMAS
    """Adversarial strengths sigma_adv to sweep (0 = clean)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Seeds: each gives its own clean pool, attack draws and network initialisation."""
    attack: str = "reward-gradient"
    """Modification strategy for Table 1 and the learner variants."""
    cost_attacks: tuple[str, ...] = (
        "reward-gradient",
        "state-noise",
        "action-noise",
        "reward-noise",
    )
    """Attacks compared by cost vs damage (no-defence learner)."""
    learners: tuple[str, ...] = LEARNERS
    """Learner variants evaluated at every sigma."""
    expert: str = "heuristic"
    """'heuristic' or 'sb3:PATH' (a model zip you trust: loading it unpickles data)."""
    n_trajectories: int = 300
    """Clean pool size (demonstrations per point)."""
    n_trusted: int = 5
    """Trusted clean set T_C size (learner variants other than no-defence). Small on purpose:
    BC on 10 heuristic trajectories already matches the expert, leaving nothing to learn
    from the demonstrations."""
    n_eval: int = 100
    """Evaluation episodes per point."""
    epochs: int = 15
    """Behaviour-cloning epochs."""
    flip_frac: float = 0.8
    """Fraction of a modified trajectory's steps the attack alters (the swap: at most 0.5)."""
    min_updates: int = 600
    """At least this many gradient steps per behaviour-cloning fit."""
    workers: int = 2
    """Learner actors (each uses one CPU), and the CPUs of the local Ray instance."""
    address: str = ""
    """Run the points on the Ray cluster at this address (also RAY_ADDRESS) instead."""
    record: bool = True
    """Write DIR/sweep.mcap (every demonstration, modification, decision, episode)."""
    overwrite: bool = False
    """Replace the results of an earlier sweep in ``out``."""

    def __post_init__(self) -> None:
        if not self.sigmas:
            raise ValueError("need at least one sigma")
        for s in self.sigmas:
            check_sigma(s)
        check_seeds(self.seeds)
        for a in (self.attack, *self.cost_attacks):
            if a not in ATTACKS:
                raise ValueError(f"unknown attack {a!r}; choose from {', '.join(ATTACKS)}")
        for name in self.learners:
            if name not in LEARNERS:
                raise ValueError(f"unknown learner {name!r}; choose from {', '.join(LEARNERS)}")
        if not (2 <= self.n_trajectories <= MAX_SET_SIZE):
            raise ValueError(
                f"n_trajectories must be in [2, {MAX_SET_SIZE}], got {self.n_trajectories}"
            )
        if not (1 <= self.n_trusted <= MAX_SET_SIZE):
            raise ValueError(f"n_trusted must be in [1, {MAX_SET_SIZE}], got {self.n_trusted}")
        if self.n_eval < 1:
            raise ValueError(f"n_eval must be >= 1, got {self.n_eval}")
        if self.epochs < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs}")
        if self.min_updates < 1:
            raise ValueError(f"min_updates must be >= 1, got {self.min_updates}")
        if not (0.0 < self.flip_frac <= 1.0):
            raise ValueError(f"flip_frac must be in (0, 1], got {self.flip_frac!r}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.expert != "heuristic" and not self.expert.startswith("sb3:"):
            raise ValueError(f"unknown expert {self.expert!r}; use 'heuristic' or 'sb3:PATH'")
        load_expert(self.expert)  # a bad model file is named before any work starts

    def actor_config(self) -> ActorConfig:
        """What the sweep's expert and learner actors are built with: Algorithm 1 with its
        default parameters but the sweep's epochs and gradient steps."""
        return ActorConfig(
            expert=self.expert,
            attack=self.attack,
            flip_frac=self.flip_frac,
            n_pool=self.n_trajectories,
            n_trusted=self.n_trusted,
            learner=LearnerConfig(epochs=self.epochs, min_updates=self.min_updates),
        )

    @classmethod
    def fast(cls, **overrides: Any) -> SweepConfig:
        """A preset that runs in well under a minute (for tests and smoke runs)."""
        base = dict(
            sigmas=(0.0, 0.54),
            seeds=(0,),
            n_trajectories=30,
            n_trusted=5,
            n_eval=6,
            epochs=3,
            min_updates=60,
            cost_attacks=("reward-gradient",),
            learners=("no-defence", "defended"),
        )
        base.update(overrides)
        return cls(**base)


# --------------------------------------------------------------------------- actors


def _point_entropy(seed: int, sigma: float, attack: str) -> list[int]:
    """Seed of the attack's draws at one point: a function of (seed, sigma, attack) only."""
    tag = int.from_bytes(hashlib.sha256(attack.encode()).digest()[:4], "little")
    return [int(seed), round(sigma * 10_000), tag]


# --------------------------------------------------------------------------- driver


def _match_of(key: tuple[int, float, str]) -> str:
    """The recording's match id of the point (seed, sigma, attack)."""
    seed, sigma, attack = key
    return point_match_id(seed, attack, sigma)


Job = tuple[int, float, str, tuple[str, ...]]
"""A sweep point: (seed, sigma, attack, the learner variants trained on it)."""


def point_jobs(cfg: SweepConfig) -> list[Job]:
    """Every point of the sweep, in the order of its outputs: per seed and sigma, the run's
    attack with every learner variant, then (sigma > 0) each other cost attack with the
    no-defence learner."""
    jobs = []
    for seed in cfg.seeds:
        for sigma in cfg.sigmas:
            jobs.append((seed, sigma, cfg.attack, tuple(cfg.learners)))
            if sigma > 0:
                for a in cfg.cost_attacks:
                    if a != cfg.attack:
                        jobs.append((seed, sigma, a, ("no-defence",)))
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
    """Modified/clean partitions vs rejected/accepted, from the ground truth (referee side)."""
    c = Confusion.of(partition_modified(decisions, mods), [not d.accepted for d in decisions])
    return {
        "modified": c.modified,
        "clean": c.clean,
        "rejected": c.rejected,
        "tp": c.modified_rejected,
        "fp": c.clean_rejected,
        "fn": c.modified_accepted,
        "tn": c.clean_accepted,
    }


def _rates(c: dict[str, int]) -> dict[str, float]:
    """Precision and recall of the summed counts ``c``; NaN where undefined (sweep.json's form)."""
    conf = Confusion(
        modified_rejected=c["tp"],
        modified_accepted=c["fn"],
        clean_rejected=c["fp"],
        clean_accepted=c["tn"],
    )
    return {
        k: float("nan") if v is None else v
        for k, v in (("precision", conf.precision), ("recall", conf.recall))
    }


def detection_table(ordered: list[dict], learner: str = "defended") -> list[dict]:
    """Precision and recall of rejecting modified partitions per (attack, sigma), seeds pooled."""
    rows: dict[tuple[str, float], dict[str, int]] = {}
    for r in ordered:
        for res in r["results"]:
            if res["learner"] != learner or not res["decisions"]:
                continue
            c = _confusion(res["decisions"], r["mods"])
            acc = rows.setdefault((r["attack"], r["sigma"]), dict.fromkeys(c, 0))
            for k, v in c.items():
                acc[k] += v
    return [{"attack": a, "sigma": s, **c, **_rates(c)} for (a, s), c in sorted(rows.items())]


def _point_record(job_result: dict, res: dict) -> dict:
    st = res["stats"]
    extra = {}
    if res["decisions"]:
        c = _confusion(res["decisions"], job_result["mods"])
        extra = {"detection": {**c, **_rates(c)}}
    return {
        "sigma": job_result["sigma"],
        "learner": res["learner"],
        "seed": job_result["seed"],
        "attack": job_result["attack"],
        **st.summary(),
        "cost_per_demo": job_result["cost_per_demo"],
        "n_modified": len(job_result["mods"]),
        "seconds": round(res["seconds"], 2),
        **extra,
    }


def run_sweep(cfg: SweepConfig, *, progress: bool = True) -> dict:
    """Run every point, write sweep.json, report.md, the plot and the recording."""
    out = prepare_out_dir(Path(cfg.out), marker="sweep.json", overwrite=cfg.overwrite)
    if progress:
        print("config: " + json.dumps(dataclasses.asdict(cfg)), file=sys.stderr)
    jobs = point_jobs(cfg)
    t0 = time.perf_counter()
    bar = tqdm(
        total=sum(len(j[3]) for j in jobs),
        desc="sweep (point, learner)",
        unit="eval",
        disable=not progress,
        file=sys.stderr,
    )
    try:
        results, seed_data = _run_on_actors(cfg, jobs, bar)
    finally:
        bar.close()
    # Deterministic order for every output, whatever order points finished in.
    ordered = [results[job[:3]] for job in jobs]
    points = [_point_record(r, res) for r in ordered for res in r["results"]]
    doc = {
        "config": dataclasses.asdict(cfg),
        "points": points,
        "detection": detection_table(ordered),
        "wall_seconds": round(time.perf_counter() - t0, 1),
    }
    write_sweep_report(out, doc, ordered)
    write_atomic(out / "sweep.json", json.dumps(doc, indent=2))
    if cfg.record:
        record_sweep(out / "sweep.mcap", cfg, ordered, seed_data)
    return doc


def _run_on_actors(cfg: SweepConfig, jobs, bar) -> tuple[dict[tuple, dict], dict[int, tuple]]:
    """Every point on the tournament's actors: one :class:`ExpertActor` per seed (its clean
    pool, the attacks), ``cfg.workers`` :class:`LearnerActor` s (each learner variant of a
    point is one ``sweep_fit``; a fresh learner per seed is built once per actor and
    cloned) and as many :class:`EvaluatorActor` s. ``trusted-only`` ignores the
    demonstrations, so it is trained and evaluated once per seed and its result repeated
    at every sigma. The driver is the referee: it alone receives the modifications (and
    makes the oracle's decisions from them).

    Returns the results per (seed, sigma, attack) and the (pool, trusted set) per seed.
    """
    started = init_ray(cfg.address, cfg.workers)
    actors: list[Any] = []
    evaluators = None
    try:
        acfg = cfg.actor_config()
        seeds = list(dict.fromkeys(j[0] for j in jobs))
        experts = {s: ExpertActor.options(scheduling_strategy="SPREAD").remote(acfg) for s in seeds}
        ready = {s: experts[s].setup.remote(s) for s in seeds}
        cpus = int(ray.cluster_resources().get("CPU", 1))
        n_fits = sum(len(j[3]) for j in jobs)
        learners = [
            LearnerActor.options(scheduling_strategy="SPREAD").remote(acfg)
            for _ in range(max(1, min(cfg.workers, cpus, n_fits)))
        ]
        evaluators = EvaluatorPool.start(len(learners), "LunarLander-v3")
        actors = [*experts.values(), *learners]
        seeds_eval = eval_seeds(cfg.n_eval)

        # the attacks (every point at once: the experts work through them in order)
        attacked: dict[Any, tuple] = {}  # demos ref -> job
        point_refs: dict[tuple, tuple] = {}
        for job in jobs:
            seed, sigma, attack, _ = job
            d, m = (
                experts[seed]
                .attacked.options(num_returns=2)
                .remote(sigma, attack, _point_entropy(seed, sigma, attack), ready[seed])
            )
            attacked[d] = job
            point_refs[job[:3]] = (d, m)

        first_of_seed = first_points(jobs)
        fits = learner_fits(jobs)
        waiting_oracle = {k for k, n in fits if n == "oracle"}
        queue = [f for f in fits if f[1] != "oracle"]  # the oracle's wait for the referee
        oracle_of: dict[tuple, list] = {}
        held: list[set] = [set() for _ in learners]  # seeds whose fresh learner each has built
        idle = list(range(len(learners)))
        in_fit: dict[Any, tuple[int, tuple, str]] = {}
        in_eval: dict[Any, tuple[tuple, str, tuple, float]] = {}
        done: dict[tuple[tuple, str], dict] = {}
        points: dict[tuple, dict] = {}

        def pick(i: int) -> tuple[tuple, str] | None:
            """The next fit for learner i: one of a seed it holds, else of a seed no
            learner holds yet, else the first waiting (a fresh learner per seed is built
            once per actor)."""
            if not queue:
                return None
            anyone = set().union(*held)
            for want in (lambda k: k[0] in held[i], lambda k: k[0] not in anyone, lambda k: True):
                for n, f in enumerate(queue):
                    if want(f[0]):
                        return queue.pop(n)
            return None

        def dispatch() -> None:
            while idle and queue:
                i = idle.pop(0)
                f = pick(i)
                key, name = f
                if name != "no-defence":  # the variants that build the seed's fresh learner
                    held[i].add(key[0])
                demos_ref = point_refs[key][0]
                ref = learners[i].sweep_fit.remote(
                    key[0], name, demos_ref, oracle_of.get(key) if name == "oracle" else None
                )
                in_fit[ref] = (i, key, name)

        dispatch()
        while attacked or in_fit or in_eval or queue:
            ready_refs, _ = ray.wait([*attacked, *in_fit, *in_eval], num_returns=1)
            ref = ready_refs[0]
            if ref in attacked:
                job = attacked.pop(ref)
                key = job[:3]
                demos, mods = ray.get(list(point_refs[key]))
                n = len(demos)
                points[key] = {
                    "seed": key[0],
                    "sigma": key[1],
                    "attack": key[2],
                    "demos": demos,
                    "mods": mods,
                    "cost_per_demo": float(sum(m.cost for m in mods) / n),
                }
                if key in waiting_oracle:  # the referee's decisions, from the ground truth
                    oracle_of[key] = oracle_decisions(demos, mods, acfg.learner)
                    queue.append((key, "oracle"))
            elif ref in in_fit:
                i, key, name = in_fit.pop(ref)
                fit = ray.get(ref)
                idle.append(i)
                ev_ref = evaluators.evaluate(
                    fit.weights, seeds_eval, match=_match_of(key), round=0, learner=name
                )
                in_eval[ev_ref] = (key, name, fit.decisions, fit.seconds)
            else:
                key, name, decisions, fit_s = in_eval.pop(ref)
                evaluators.release(ref)
                evaluation = ray.get(ref)
                episodes = evaluation.episodes
                stats = EvalStats.from_returns(
                    [ep.ret for ep in episodes],
                    [ep.seed for ep in episodes],
                    [ep.length for ep in episodes],
                )
                done[(key, name)] = {
                    "learner": name,
                    "stats": stats,
                    "episodes": episodes,
                    "decisions": decisions,
                    "seconds": fit_s + evaluation.seconds,
                }
                bar.update(
                    sum(1 for j in jobs if j[0] == key[0] and name in j[3])
                    if name == "trusted-only"
                    else 1
                )
            dispatch()

        pools = ray.get([experts[s].pool_trajectories.remote() for s in seeds])
        # from a learner that built the seed's fresh learner (any, if none did)
        holder = {s: next((i for i, h in enumerate(held) if s in h), 0) for s in seeds}
        trusted = ray.get([learners[holder[s]].sweep_trusted.remote(s) for s in seeds])
        seed_data = {s: (p, t) for s, p, t in zip(seeds, pools, trusted, strict=True)}
        results: dict[tuple, dict] = {}
        for job in jobs:
            key = job[:3]
            res = []
            for name in job[3]:
                if name == "trusted-only" and first_of_seed[job[0]] != key:
                    # the same learner and the same evaluation: one result, repeated
                    first = done[(first_of_seed[job[0]], name)]
                    match = _match_of(key)
                    res.append(
                        {
                            **first,
                            "seconds": 0.0,
                            "episodes": tuple(
                                dataclasses.replace(ep, match=match) for ep in first["episodes"]
                            ),
                        }
                    )
                else:
                    res.append(done[(key, name)])
            results[key] = {**points[key], "results": res}
        return results, seed_data
    finally:
        for a in actors:
            ray.kill(a)
        if evaluators is not None:
            evaluators.kill()
        if started:
            ray.shutdown()
