"""``lfd-arena sweep``: the paper's Table 1 (and Figure 3) on LunarLander.

For every seed, a clean pool of expert trajectories (and a small trusted clean set) is
generated; for every sigma the adversary modifies that fraction of the pool, a learner is
trained on the demonstrations, and the learned policy is evaluated on seeded episodes
disjoint from every training seed. The points run on the tournament's actors
(:mod:`harness.distributed.actors`: an expert per seed, ``--workers`` learners and as many
evaluators) on a local Ray instance by default, or on the cluster at ``--address``; each
point's result depends only on (seed, sigma, attack, learner), so the output does not
depend on the number of CPUs or the order in which points finish.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import ray
from tqdm import tqdm

from components.referee import oracle_decisions
from components.types import EvalStats
from harness.distributed.actors import ExpertActor, LearnerActor, init_ray
from harness.distributed.evaluators import EvaluatorPool
from harness.outputs import (
    disk_full,
    lock_run_dir,
    out_of_space,
    prepare_out_dir,
    unlock_run_dir,
)
from harness.reporting.provenance import run_platform
from harness.reporting.sweep_report import write_sweep_report
from harness.seeds import sweep_eval_seeds
from harness.sweep.config import RESUMABLE, SweepConfig, config_of_recording
from harness.sweep.limits import check_sweep_fits
from harness.sweep.points import (
    Job,
    compact,
    detection_table,
    first_points,
    kept_results,
    learner_fits,
    match_of,
    point_entropy,
    point_jobs,
    point_record,
    seed_tables,
)
from harness.sweep.recording import (
    INTERRUPTED,
    RECORDING,
    SweepRecorder,
    copy_complete,
    count_complete,
)
from harness.tournament.resume import recover_best
from recordings import write_atomic
from recordings.reader import open_recording

__all__ = [
    "RESUMABLE",
    "Job",
    "SweepConfig",
    "first_points",
    "learner_fits",
    "point_jobs",
    "run_sweep",
]


def run_sweep(
    cfg: SweepConfig | None,
    *,
    progress: bool = True,
    resume: Path | str | None = None,
    runtime: dict[str, Any] | None = None,
) -> dict:
    """Run every point, write the recording as points complete, then report.md, the plot
    and sweep.json (last: it marks a complete sweep).

    ``resume``: the output directory of an interrupted sweep (its recording holds the
    configuration and the completed points: only the others run; ``runtime``: values of
    :data:`RESUMABLE`). A full disk stops the sweep with :class:`~harness.outputs.OutOfSpace`;
    the completed points stay in the recording for ``--resume``.
    """
    if resume is not None:
        out = Path(resume)
        if not out.is_dir():
            raise ValueError(f"{str(out)!r} is not a sweep directory")
        if (out / "sweep.json").exists():
            raise ValueError(
                f"{str(out)!r} is a completed sweep (sweep.json exists); nothing to resume"
            )
        unknown = sorted(set(runtime or {}) - set(RESUMABLE))
        if unknown:
            raise ValueError(f"--resume takes only {', '.join(RESUMABLE)} besides the directory")
    else:
        assert cfg is not None
        out = Path(cfg.out)
        if (out / RECORDING).exists() and not (out / "sweep.json").exists() and not cfg.overwrite:
            raise ValueError(
                f"{str(out)!r} holds an interrupted sweep ({RECORDING} without "
                f"sweep.json); continue it with --resume {out} or pass --overwrite"
            )
        check_sweep_fits(cfg, out)  # before anything is created
        out = prepare_out_dir(out, marker="sweep.json", overwrite=cfg.overwrite)
    lock = lock_run_dir(out)
    source = None
    try:
        if resume is not None:
            try:
                source = recover_best(out, RECORDING, INTERRUPTED, count_complete)
            except OSError as exc:
                if (full := disk_full(exc)) is None:
                    raise
                raise out_of_space(
                    full,
                    "the interrupted sweep is unchanged: free more space and run --resume again",
                ) from None
            with open_recording(source) as rec:
                config = rec.run_config()
            if not config:
                raise ValueError(f"cannot resume: {source.name} has no run configuration")
            cfg = config_of_recording(config, out, runtime or {})
            check_sweep_fits(cfg, out)
        assert cfg is not None
        return _sweep(cfg, out, source, progress=progress)
    finally:
        unlock_run_dir(out, lock)


def _stopped(out: Path, kept: bool) -> str:
    """What a sweep stopped by a full disk keeps, and how to go on."""
    if not kept:
        return "the sweep stopped before any point was recorded; nothing is kept"
    return (
        f"the sweep stopped; its recording keeps every completed point: free space, then "
        f"continue it with `lfd-arena sweep --resume {out}`"
    )


def _sweep(cfg: SweepConfig, out: Path, source: Path | None, *, progress: bool) -> dict:
    if progress:
        print("config: " + json.dumps(dataclasses.asdict(cfg)), file=sys.stderr)
    jobs = point_jobs(cfg)
    t0 = time.perf_counter()
    recorder = SweepRecorder(out / RECORDING, dataclasses.asdict(cfg)) if cfg.record else None
    kept: dict[tuple, dict] = {}
    kept_trusted: dict[int, dict] = {}
    recorded_seeds: set[int] = set()
    try:
        if source is not None and recorder is not None:
            lcfg = cfg.actor_config().learner
            scorers: dict = {}  # seed -> the scorer of its recorded T_C (repair's decisions)

            def keep(kp) -> None:
                res = kept_results(kp, lcfg, scorers)
                for r in res:
                    if r["learner"] == "trusted-only":
                        kept_trusted[kp.seed] = r
                kept[(kp.seed, kp.sigma, kp.attack)] = compact(
                    kp.seed, kp.sigma, kp.attack, kp.demos, kp.mods, res
                )

            recorded_seeds = copy_complete(
                source, recorder.writer, cfg.n_trajectories, cfg.n_trusted, keep
            )
            kept = {k: v for k, v in kept.items() if k in {j[:3] for j in jobs}}
            if progress:
                print(f"resuming {out}: {len(kept)} completed points kept", file=sys.stderr)
        total = sum(len(j[3]) for j in jobs)
        bar = tqdm(
            total=total,
            initial=sum(len(j[3]) for j in jobs if j[:3] in kept),
            desc="sweep (point, learner)",
            unit="eval",
            disable=not progress,
            file=sys.stderr,
        )
        try:
            todo = [j for j in jobs if j[:3] not in kept]
            results = (
                _run_on_actors(cfg, todo, bar, recorder, recorded_seeds, kept_trusted)
                if todo
                else {}
            )
        finally:
            bar.close()
        n_messages = recorder.finish() if recorder is not None else 0
    except BaseException as exc:
        kept_any = source is not None or (recorder is not None and recorder.points > 0)
        if recorder is not None:
            try:
                recorder.writer.finish()  # a valid file of what completed (for --resume)
            except OSError:
                pass  # the write that failed closed it: recoverable as it is
            if not kept_any:  # nothing completed: no half-written run
                (out / RECORDING).unlink(missing_ok=True)
        full = disk_full(exc)
        if full is None:
            raise
        raise out_of_space(full, _stopped(out, kept_any)) from None
    results.update(kept)
    # Deterministic order for every output, whatever order points finished in.
    ordered = [results[job[:3]] for job in jobs]
    points = [point_record(r, res) for r in ordered for res in r["results"]]
    doc = {
        "config": dataclasses.asdict(cfg),
        "points": points,
        "detection": detection_table(ordered),
        **seed_tables(ordered),
        "wall_seconds": round(time.perf_counter() - t0, 1),
        "platform": run_platform(),
    }
    if kept:
        doc["resumed_points"] = len(kept)
    if recorder is not None:
        doc["recorded_messages"] = n_messages
    try:  # sweep.json last: it marks a complete sweep
        write_sweep_report(out, doc, ordered)
        write_atomic(out / "sweep.json", json.dumps(doc, indent=2))
    except OSError as exc:
        if (full := disk_full(exc)) is None:
            raise
        raise out_of_space(full, _stopped(out, cfg.record)) from None
    if source is not None:
        source.unlink(missing_ok=True)
    return doc


def _run_on_actors(
    cfg: SweepConfig, jobs, bar, recorder, recorded_seeds: set[int], kept_trusted: dict[int, dict]
) -> dict[tuple, dict]:
    """Every point of ``jobs`` on the tournament's actors: an :class:`ExpertActor` per
    seed (its clean pool, the attacks), ``cfg.workers`` :class:`LearnerActor` s (each
    learner variant of a point is one ``sweep_fit``; a fresh learner per seed is built once
    per actor and cloned) and as many :class:`EvaluatorActor` s. ``trusted-only`` ignores
    the demonstrations, so it is trained and evaluated once per seed (``kept_trusted``:
    seeds whose result an interrupted run recorded) and its result repeated at every
    sigma. The driver is the referee: it alone receives the modifications (and makes the
    oracle's decisions from them).

    Memory: the experts work one seed after the other (seed k+1's expert starts when seed
    k's attacks are done, and each is stopped then, and only once few of the points
    attacked are still to be recorded), the learners drop a seed's fresh
    learner once its fits are done, and a point's demonstrations are dropped once it is
    recorded, so what is held does not grow with the seeds.

    Each point is recorded by ``recorder`` (None: not recorded) as soon as all its
    variants are evaluated, after its seed's pool and trusted set (``recorded_seeds``: the
    seeds whose pools are in the recording already). Returns the compact results per
    (seed, sigma, attack).
    """
    started = init_ray(cfg.address, cfg.workers)
    actors: list[Any] = []
    experts: dict[int, Any] = {}
    evaluators = None
    try:
        acfg = cfg.actor_config()
        lcfg = acfg.learner
        seeds = list(dict.fromkeys(j[0] for j in jobs))
        # trusted-only: fitted once per seed, for its first job that has it
        first_of_seed: dict[int, tuple] = {}
        for job in jobs:
            if "trusted-only" in job[3] and job[0] not in kept_trusted:
                first_of_seed.setdefault(job[0], job[:3])
        fits: list[tuple[tuple, str]] = [
            (job[:3], name)
            for job in jobs
            for name in job[3]
            if name != "trusted-only" or first_of_seed.get(job[0]) == job[:3]
        ]
        cpus = int(ray.cluster_resources().get("CPU", 1))
        learners = [
            LearnerActor.options(scheduling_strategy="SPREAD").remote(acfg)
            for _ in range(max(1, min(cfg.workers, cpus, len(fits))))
        ]
        evaluators = EvaluatorPool.start(len(learners), "LunarLander-v3")
        actors = list(learners)

        names_of = {job[:3]: job[3] for job in jobs}
        need = {job[:3]: set(job[3]) for job in jobs}  # variants not evaluated yet
        done: dict[tuple[tuple, str], dict] = {}
        for job in jobs:  # trusted-only results an interrupted run recorded
            if "trusted-only" in job[3] and job[0] in kept_trusted:
                done[(job[:3], "trusted-only")] = {**kept_trusted[job[0]], "seconds": 0.0}
                need[job[:3]].discard("trusted-only")
                bar.update(1)
        waiting_oracle = {k for k, n in fits if n == "oracle"}
        queue: list[tuple[tuple, str]] = []  # fits whose attack is submitted (the oracle's: done)
        oracle_of: dict[tuple, list] = {}
        held: list[set] = [set() for _ in learners]  # seeds whose fresh learner each has built
        idle = list(range(len(learners)))
        attacked: dict[Any, tuple] = {}  # demos ref -> job
        point_refs: dict[tuple, tuple] = {}
        attacks_left: dict[int, int] = {}
        in_fit: dict[Any, tuple[int, tuple, str]] = {}
        in_eval: dict[Any, tuple[tuple, str, tuple, float]] = {}
        points: dict[tuple, dict] = {}  # attacked points not recorded yet
        pending: list[tuple] = []  # points evaluated, to record
        pool_ref: dict[int, Any] = {}
        trusted_ref: dict[int, Any] = {}
        results: dict[tuple, dict] = {}
        to_start = list(seeds)
        fits_left = {s: sum(1 for k, _ in fits if k[0] == s) for s in seeds}

        def forget_done(seed: int) -> None:
            """Once a seed's fits are done (and its trusted set is recorded), the learners
            drop its fresh learner."""
            if fits_left[seed] or (recorder is not None and seed not in recorded_seeds):
                return
            for i, h in enumerate(held):
                if seed in h:
                    learners[i].forget.remote(seed)
                    h.discard(seed)

        def start_expert() -> None:
            """The next seed's expert: its clean pool (for the recording) and every attack
            of the seed, in job order."""
            seed = to_start.pop(0)
            e = experts[seed] = ExpertActor.options(scheduling_strategy="SPREAD").remote(acfg)
            ready = e.setup.remote(seed)
            if recorder is not None and seed not in recorded_seeds:
                pool_ref[seed] = e.pool_trajectories.remote()
            mine = [job for job in jobs if job[0] == seed]
            attacks_left[seed] = len(mine)
            for job in mine:
                _, sigma, attack, _ = job
                d, m = e.attacked.options(num_returns=2).remote(
                    sigma, attack, point_entropy(seed, sigma, attack), ready
                )
                attacked[d] = job
                point_refs[job[:3]] = (d, m)
            queue.extend(f for f in fits if f[0][0] == seed and f[1] != "oracle")

        def pick(i: int) -> tuple[tuple, str]:
            """The next fit for learner i (``queue`` is not empty): one of a seed it holds,
            else of a seed no learner holds yet, else the first waiting (a fresh learner per
            seed is built once per actor)."""
            anyone = set().union(*held)
            for want in (lambda k: k[0] in held[i], lambda k: k[0] not in anyone):
                for n, f in enumerate(queue):
                    if want(f[0]):
                        return queue.pop(n)
            return queue.pop(0)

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
                if (
                    name != "no-defence"
                    and recorder is not None
                    and key[0] not in recorded_seeds
                    and key[0] not in trusted_ref
                ):  # from the actor that builds it anyway
                    trusted_ref[key[0]] = learners[i].sweep_trusted.remote(key[0])

        def seed_refs(seed: int) -> list[Any]:
            """The pool and trusted set of ``seed`` for the recording (the trusted set is
            asked of a learner that built the seed's fresh learner, else of any)."""
            if seed not in trusted_ref:
                i = next((j for j, h in enumerate(held) if seed in h), 0)
                held[i].add(seed)
                trusted_ref[seed] = learners[i].sweep_trusted.remote(seed)
            return [pool_ref[seed], trusted_ref[seed]]

        def record_ready() -> list[Any]:
            """Record every evaluated point whose seed's pool and trusted set are at hand;
            returns the pool and trusted-set references the others wait for."""
            waiting: list[Any] = []
            for key in list(pending):
                seed = key[0]
                if recorder is not None and seed not in recorded_seeds:
                    refs = seed_refs(seed)
                    ready, _ = ray.wait(refs, num_returns=2, timeout=0)
                    if len(ready) < 2:
                        waiting += [r for r in refs if r not in ready and r not in waiting]
                        continue
                    pool, trusted = ray.get(refs)
                    recorder.pool(seed, pool, trusted)
                    recorded_seeds.add(seed)
                    del pool_ref[seed], trusted_ref[seed], pool, trusted
                    forget_done(seed)
                r = points.pop(key)
                res = [done.pop((key, name)) for name in names_of[key]]
                if recorder is not None:
                    recorder.point(seed, key[1], key[2], r["demos"], r["mods"], res)
                results[key] = compact(seed, key[1], key[2], r["demos"], r["mods"], res)
                pending.remove(key)
                del point_refs[key]
            return waiting

        def evaluated(key: tuple) -> None:
            if not need[key] and key in points and key not in pending:
                pending.append(key)

        # the next seed's expert starts when fewer points than this are attacked and not
        # recorded yet: work for the learners while it builds its pool, and the points
        # held do not pile up when the experts are faster than the learners
        ahead = 2 * len(learners) + 2
        while True:
            waiting = record_ready()
            if to_start and not experts and len(point_refs) < ahead:
                start_expert()
            dispatch()
            wait_on = [*attacked, *in_fit, *in_eval, *waiting]
            if not wait_on:
                if pending or queue or to_start or points:  # pragma: no cover - a bug
                    raise RuntimeError(
                        "the sweep's scheduler has nothing to wait for but "
                        f"{len(pending) + len(queue) + len(points)} items left"
                    )
                break
            ref = ray.wait(wait_on, num_returns=1)[0][0]
            if ref in attacked:
                job = attacked.pop(ref)
                key = job[:3]
                demos, mods = ray.get(list(point_refs[key]))
                points[key] = {"demos": demos, "mods": mods}
                if key in waiting_oracle:  # the referee's decisions, from the ground truth
                    oracle_of[key] = oracle_decisions(demos, mods, lcfg)
                    queue.append((key, "oracle"))
                evaluated(key)
                seed = key[0]
                attacks_left[seed] -= 1
                if attacks_left[seed] == 0:  # the seed's expert is done (its pool too)
                    ray.kill(experts.pop(seed))
            elif ref in in_fit:
                i, key, name = in_fit.pop(ref)
                fit = ray.get(ref)
                idle.append(i)
                fits_left[key[0]] -= 1
                forget_done(key[0])
                ev_ref = evaluators.evaluate(
                    fit.weights,
                    sweep_eval_seeds(key[0], cfg.n_eval),
                    match=match_of(key),
                    round=0,
                    learner=name,
                )
                in_eval[ev_ref] = (key, name, fit.decisions, fit.seconds)
            elif ref in in_eval:
                key, name, decisions, fit_s = in_eval.pop(ref)
                evaluators.release(ref)
                evaluation = ray.get(ref)
                episodes = evaluation.episodes
                stats = EvalStats.from_returns(
                    [ep.ret for ep in episodes],
                    [ep.seed for ep in episodes],
                    [ep.length for ep in episodes],
                )
                res = {
                    "learner": name,
                    "stats": stats,
                    "episodes": episodes,
                    "decisions": decisions,
                    "seconds": fit_s + evaluation.seconds,
                }
                if name == "trusted-only":  # the same learner and evaluation at every sigma
                    for job in jobs:
                        if job[0] == key[0] and name in job[3]:
                            done[(job[:3], name)] = (
                                res if job[:3] == key else {**res, "seconds": 0.0}
                            )
                            need[job[:3]].discard(name)
                            evaluated(job[:3])
                            bar.update(1)
                else:
                    done[(key, name)] = res
                    need[key].discard(name)
                    evaluated(key)
                    bar.update(1)
        return results
    finally:
        for a in [*actors, *experts.values()]:
            ray.kill(a)
        if evaluators is not None:
            evaluators.kill()
        if started:
            ray.shutdown()
