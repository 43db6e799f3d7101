"""``lfd-arena sweep``: the paper's Table 1 (and Figure 3) on LunarLander.

For every seed, a clean pool of expert trajectories (and a small trusted clean set) is
generated; for every sigma the adversary modifies that fraction of the pool, a learner is
trained on the demonstrations, and the learned policy is evaluated on seeded episodes
disjoint from every training seed. Points run as Ray tasks (a local instance by default,
or the cluster at ``--address``); each point's result depends only on (seed, sigma,
attack, learner), so the output does not depend on the number of CPUs or their order.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PAPER_TABLE1", "SweepConfig", "run_sweep"]

PAPER_SIGMAS = (0.0, 0.09, 0.27, 0.36, 0.54, 0.81)
PAPER_TABLE1 = {
    0.0: (255.442, 59.684, 269.892, 321.466, 4.208),
    0.09: (249.317, 72.815, 273.523, 317.399, -24.531),
    0.27: (223.216, 108.883, 269.182, 319.449, -205.077),
    0.36: (12.594, 116.8456, 10.6957, 307.636, -348.0903),
    0.54: (-223.1203, 152.946, -197.742, 47.818, -645.412),
    0.81: (-492.673, 199.096, -569.918, 55.339, -773.953),
}
"""The paper's Table 1: sigma -> (average, std, median, max, min)."""

LEARNERS = ("no-defence", "trusted-only", "defended", "oracle")
SEEDS_PER_BLOCK = 10_000
"""Seed k's clean pool uses reset seeds k*10000 + i; its trusted set k*10000 + 5000 + i."""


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
    cost_attacks: tuple[str, ...] = ("reward-gradient", "state-noise", "action-noise", "reward-noise")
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
    min_updates: int = 600
    """At least this many gradient steps per behaviour-cloning fit."""
    """Fraction of a modified trajectory's steps the attack alters (the swap: at most 0.5)."""
    workers: int = 2
    """CPUs of the local Ray instance the points run on (1: run in this process, no Ray)."""
    address: str = ""
    """Run the points on the Ray cluster at this address (also RAY_ADDRESS) instead."""
    record: bool = True
    """Write DIR/sweep.mcap (every demonstration, modification, decision, episode)."""
    overwrite: bool = False
    """Replace the results of an earlier sweep in ``out``."""

    def __post_init__(self) -> None:
        from components.attacks import ATTACKS, check_sigma
        from components.experts import load_expert

        if not self.sigmas:
            raise ValueError("need at least one sigma")
        for s in self.sigmas:
            check_sigma(s)
        if not self.seeds:
            raise ValueError("need at least one seed")
        for s in self.seeds:
            if not (0 <= int(s) < 99):
                raise ValueError(f"seeds must be in [0, 99), got {s!r}")
        for a in (self.attack, *self.cost_attacks):
            if a not in ATTACKS:
                raise ValueError(f"unknown attack {a!r}; choose from {', '.join(ATTACKS)}")
        for name in self.learners:
            if name not in LEARNERS:
                raise ValueError(f"unknown learner {name!r}; choose from {', '.join(LEARNERS)}")
        if not (2 <= self.n_trajectories <= SEEDS_PER_BLOCK // 2):
            raise ValueError(f"n_trajectories must be in [2, {SEEDS_PER_BLOCK // 2}], got {self.n_trajectories}")
        if not (1 <= self.n_trusted <= SEEDS_PER_BLOCK // 2):
            raise ValueError(f"n_trusted must be in [1, {SEEDS_PER_BLOCK // 2}], got {self.n_trusted}")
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

    @classmethod
    def fast(cls, **overrides: Any) -> SweepConfig:
        """A preset that runs in well under a minute (for tests and smoke runs)."""
        base = dict(
            sigmas=(0.0, 0.54), seeds=(0,), n_trajectories=30, n_trusted=5, n_eval=6,
            epochs=3, min_updates=60, cost_attacks=("reward-gradient",),
            learners=("no-defence", "defended"),
        )
        base.update(overrides)
        return cls(**base)


# --------------------------------------------------------------------------- workers

_CACHE: dict[tuple, Any] = {}


def _seed_data(cfg: SweepConfig, seed: int):
    """Clean pool, trusted set, reward model and cost scale of one seed (cached per process)."""
    key = ("data", cfg.expert, cfg.n_trajectories, cfg.n_trusted, seed)
    if key not in _CACHE:
        from components.attacks import CostScale
        from components.experts import generate_trajectories, load_expert
        from components.reward_grad import RewardModel

        expert = load_expert(cfg.expert)
        base = seed * SEEDS_PER_BLOCK
        pool = generate_trajectories(expert, range(base, base + cfg.n_trajectories))
        trusted = generate_trajectories(
            expert,
            range(base + SEEDS_PER_BLOCK // 2, base + SEEDS_PER_BLOCK // 2 + cfg.n_trusted),
            ids=range(cfg.n_trajectories, cfg.n_trajectories + cfg.n_trusted),
        )
        model = RewardModel.fit(pool, seed=seed)
        _CACHE[key] = (expert, pool, trusted, model, CostScale.fit(pool))
    return _CACHE[key]


def _point_rng(seed: int, sigma: float, attack: str) -> np.random.Generator:
    tag = int.from_bytes(hashlib.sha256(attack.encode()).digest()[:4], "little")
    return np.random.default_rng([seed, round(sigma * 10_000), tag])


def run_point(cfg: SweepConfig, seed: int, sigma: float, attack: str, learners: Sequence[str]) -> dict:
    """Attack one seed's pool at one sigma and train/evaluate each learner variant."""
    import torch

    torch.set_num_threads(1)
    from components.attacks import make_attack
    from components.evaluation import evaluate
    from components.policies import stack_transitions, train_bc

    expert, pool, trusted, model, scale = _seed_data(cfg, seed)
    atk = make_attack(attack, expert=expert, reward_model=model, scale=scale, flip_frac=cfg.flip_frac)
    demos, mods = atk.apply(pool, sigma, _point_rng(seed, sigma, attack))
    results = []
    base = None  # the defence's learner variants of this point share one fresh learner
    for name in learners:
        t0 = time.perf_counter()
        if name == "no-defence":
            obs, acts, w = stack_transitions(demos)
            policy = train_bc(obs, acts, w, seed=seed, epochs=cfg.epochs, min_updates=cfg.min_updates)
            decisions: list = []
        else:  # learner variants of the defence (components.learner)
            from components.learner import DefendedLearner, LearnerConfig, sweep_learner

            lcfg = dataclasses.replace(LearnerConfig(min_updates=cfg.min_updates), epochs=cfg.epochs)
            if base is None:
                base = DefendedLearner(trusted, lcfg, seed=seed)
            policy, decisions = sweep_learner(
                name, trusted=trusted, demos=demos, mods=mods, seed=seed, epochs=cfg.epochs,
                cfg=lcfg, base=base,
            )
        stats, episodes = evaluate(policy, cfg.n_eval, return_episodes=True)
        results.append({
            "learner": name,
            "stats": stats,
            "episodes": episodes,
            "decisions": decisions,
            "seconds": time.perf_counter() - t0,
        })
    n = len(demos)
    return {
        "seed": seed,
        "sigma": sigma,
        "attack": attack,
        "demos": demos,
        "mods": mods,
        "cost_per_demo": float(sum(m.cost for m in mods) / n),
        "results": results,
        "pool": pool if sigma == 0.0 else None,
        "trusted": trusted if sigma == 0.0 else None,
    }


# --------------------------------------------------------------------------- driver


def _jobs(cfg: SweepConfig) -> list[tuple[int, float, str, tuple[str, ...]]]:
    jobs = []
    for seed in cfg.seeds:
        for sigma in cfg.sigmas:
            jobs.append((seed, sigma, cfg.attack, tuple(cfg.learners)))
            if sigma > 0:
                for a in cfg.cost_attacks:
                    if a != cfg.attack:
                        jobs.append((seed, sigma, a, ("no-defence",)))
    return jobs


def _confusion(decisions, mods) -> dict[str, int]:
    """Modified/clean partitions vs rejected/accepted, from the ground truth (referee side)."""
    from components.learner import partition_modified

    truth = partition_modified(decisions, mods)
    rejected = np.array([not d.accepted for d in decisions], bool)
    return {
        "modified": int(truth.sum()), "clean": int((~truth).sum()),
        "rejected": int(rejected.sum()),
        "tp": int((truth & rejected).sum()), "fp": int((~truth & rejected).sum()),
        "fn": int((truth & ~rejected).sum()), "tn": int((~truth & ~rejected).sum()),
    }


def _rates(c: dict[str, int]) -> dict[str, float]:
    prec = c["tp"] / (c["tp"] + c["fp"]) if c["tp"] + c["fp"] else float("nan")
    rec = c["tp"] / (c["tp"] + c["fn"]) if c["tp"] + c["fn"] else float("nan")
    return {"precision": prec, "recall": rec}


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
    from tqdm import tqdm

    from harness.outputs import prepare_out_dir, write_atomic

    out = prepare_out_dir(Path(cfg.out), marker="sweep.json", overwrite=cfg.overwrite)
    if progress:
        print("config: " + json.dumps(dataclasses.asdict(cfg)), file=sys.stderr)
    jobs = _jobs(cfg)
    results: dict[tuple, dict] = {}
    recorder = _open_recorder(out, cfg) if cfg.record else None
    t0 = time.perf_counter()
    bar = tqdm(total=len(jobs), desc="sweep points", unit="pt", disable=not progress, file=sys.stderr)
    try:
        if cfg.workers == 1:
            for job in jobs:
                results[job[:3]] = run_point(cfg, *job)
                bar.update()
        else:
            results.update(_run_on_ray(cfg, jobs, bar))
    finally:
        bar.close()
    # Deterministic order for every output, whatever order points finished in.
    ordered = [results[job[:3]] for job in jobs]
    points = [_point_record(r, res) for r in ordered for res in r["results"]]
    doc = {"config": dataclasses.asdict(cfg), "points": points,
           "detection": detection_table(ordered),
           "wall_seconds": round(time.perf_counter() - t0, 1)}
    from harness.report import write_sweep_report

    write_sweep_report(out, doc, ordered)
    write_atomic(out / "sweep.json", json.dumps(doc, indent=2))
    if recorder is not None:
        _record(recorder, cfg, ordered)
    return doc


def _run_on_ray(cfg: SweepConfig, jobs, bar) -> dict[tuple, dict]:
    """Every point as a Ray task (1 CPU each), on a local instance of ``cfg.workers`` CPUs
    bound to 127.0.0.1 or on the cluster at ``cfg.address`` / RAY_ADDRESS."""
    import ray

    started = False
    if not ray.is_initialized():
        address = cfg.address or os.environ.get("RAY_ADDRESS", "")
        common = dict(include_dashboard=False, log_to_driver=False, logging_level="warning")
        if address:
            ray.init(address=address, **common)
        else:
            ray.init(num_cpus=cfg.workers, address="local", _node_ip_address="127.0.0.1", **common)
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(run_point)
        refs = {task.remote(cfg, *job): job for job in jobs}
        out: dict[tuple, dict] = {}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            try:
                out[refs[ready[0]][:3]] = ray.get(ready[0])
            except ray.exceptions.RayTaskError as err:
                cause = getattr(err, "cause", None)
                raise (cause if isinstance(cause, ValueError | OSError) else err) from None
            bar.update()
        return out
    finally:
        if started:
            ray.shutdown()


def _open_recorder(out: Path, cfg: SweepConfig):
    try:
        from recordings.writer import RecordingWriter
    except ImportError:
        return None
    return (RecordingWriter, out / "sweep.mcap")


def _record(recorder, cfg: SweepConfig, ordered: list[dict]) -> None:
    """Write the sweep's recording: one 'match' per (seed, attack, sigma) point."""
    from harness.recording import record_sweep

    klass, path = recorder
    record_sweep(klass, path, cfg, ordered)


