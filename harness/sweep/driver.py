"""The sweep's scheduler: attacks, fits and evaluations on the actors; points recorded."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import ray
from tqdm import tqdm

from components.actor_records import Evaluation, LearnerFit
from components.referee import oracle_decisions
from components.types import EvalStats, PartitionDecision
from harness.distributed.actors import ExpertActor, LearnerActor, init_ray
from harness.distributed.evaluators import EvaluatorPool
from harness.seeds import sweep_eval_seeds
from harness.sweep.config import SweepConfig
from harness.sweep.points import compact, learner_fits, match_of, point_entropy
from harness.sweep.recording import SweepRecorder
from harness.sweep.records import AttackedPoint, FitTask, Job, PointKey, PointResult, SweepFit

__all__ = ["SweepDriver", "run_points"]

Ref = Any
"""A Ray object reference."""


@dataclasses.dataclass(frozen=True)
class _Evaluating:
    """A fitted learner variant whose evaluation is in flight."""

    task: FitTask
    decisions: tuple[PartitionDecision, ...]
    fit_seconds: float


def run_points(
    cfg: SweepConfig,
    jobs: Sequence[Job],
    bar: tqdm,
    recorder: SweepRecorder | None,
    recorded_seeds: set[int],
    kept_trusted: dict[int, SweepFit],
) -> dict[PointKey, PointResult]:
    """Every point of ``jobs`` on the actors of a :class:`SweepDriver`, on the Ray instance
    at ``cfg.address`` (a local one, started and shut down here, by default)."""
    driver = SweepDriver(cfg, jobs, bar, recorder, recorded_seeds, kept_trusted)
    started = init_ray(cfg.address, cfg.workers)
    try:
        driver.start()
        return driver.run()
    finally:
        driver.stop()
        if started:
            ray.shutdown()


class SweepDriver:
    """Every point of ``jobs`` on the tournament's actors: an :class:`ExpertActor` per seed
    (its clean pool, the attacks), ``cfg.workers`` :class:`LearnerActor` s (each learner
    variant of a point is one ``sweep_fit``; a fresh learner per seed is built once per
    actor and cloned) and as many evaluators. ``trusted-only`` ignores the demonstrations,
    so it is trained and evaluated once per seed (``kept_trusted``: seeds whose result an
    interrupted run recorded) and its result repeated at every sigma. The driver is the
    referee: it alone receives the modifications (and makes the oracle's decisions from
    them).

    Memory: the experts work one seed after the other (seed k+1's expert starts when seed
    k's attacks are done, and each is stopped then, and only once few of the points
    attacked are still to be recorded), the learners drop a seed's fresh learner once its
    fits are done, and a point's demonstrations are dropped once it is recorded, so what is
    held does not grow with the seeds.

    Each point is recorded by ``recorder`` (None: not recorded) as soon as all its
    variants are evaluated, after its seed's pool and trusted set (``recorded_seeds``: the
    seeds whose pools are in the recording already; the driver adds those it records).

    A lost expert or learner actor is not retried: its error ends the sweep, whose
    recording keeps every completed point for ``--resume`` (the evaluators are restarted,
    and their evaluations retried, by Ray).
    """

    def __init__(
        self,
        cfg: SweepConfig,
        jobs: Sequence[Job],
        bar: tqdm,
        recorder: SweepRecorder | None,
        recorded_seeds: set[int],
        kept_trusted: dict[int, SweepFit],
    ) -> None:
        self.cfg = cfg
        self.acfg = cfg.actor_config()
        self.jobs = list(jobs)
        self.bar = bar
        self.recorder = recorder
        self.recorded_seeds = recorded_seeds
        self.fits = learner_fits(self.jobs, kept_trusted)
        """Every fit to run, in job order."""
        # the actors (started by start())
        self.learners: list[Any] = []
        self.evaluators: EvaluatorPool | None = None
        self.experts: dict[int, Any] = {}
        self.held: list[set[int]] = []
        """Per learner actor, the seeds whose fresh learner it has built."""
        self.idle: list[int] = []
        self.ahead = 0
        """The next seed's expert starts when fewer points than this are attacked and not
        recorded yet: work for the learners while it builds its pool, and the points held do
        not pile up when the experts are faster than the learners."""
        # per seed
        self.to_start = list(dict.fromkeys(job.seed for job in self.jobs))
        self.attacks_left: dict[int, int] = {}
        self.fits_left = {s: sum(1 for f in self.fits if f.key.seed == s) for s in self.to_start}
        self.pool_ref: dict[int, Ref] = {}
        self.trusted_ref: dict[int, Ref] = {}
        # per point
        self.learners_of = {job.key: job.learners for job in self.jobs}
        self.need = {job.key: set(job.learners) for job in self.jobs}
        """The variants of each point not evaluated yet."""
        self.point_refs: dict[PointKey, tuple[Ref, Ref]] = {}
        """The demonstrations and modifications of each point attacked and not recorded."""
        self.attacked: dict[PointKey, AttackedPoint] = {}
        """The points whose attack is at hand, until they are recorded."""
        self.oracle_of: dict[PointKey, list[PartitionDecision]] = {}
        self.waiting_oracle = {f.key for f in self.fits if f.learner == "oracle"}
        self.done: dict[FitTask, SweepFit] = {}
        self.to_record: list[PointKey] = []
        """Points every variant of which is evaluated, in the order they became so."""
        self.results: dict[PointKey, PointResult] = {}
        # the work waiting or in flight
        self.queue: list[FitTask] = []
        """Fits whose point's attack is submitted (the oracle's: done)."""
        self.attacking: dict[Ref, PointKey] = {}
        self.fitting: dict[Ref, tuple[int, FitTask]] = {}
        self.evaluating: dict[Ref, _Evaluating] = {}
        for job in self.jobs:  # trusted-only results an interrupted run recorded
            if "trusted-only" in job.learners and job.seed in kept_trusted:
                self.done[FitTask(job.key, "trusted-only")] = kept_trusted[job.seed].repeated()
                self.need[job.key].discard("trusted-only")
                bar.update(1)

    def start(self) -> None:
        """The learner actors (one per CPU, at most ``cfg.workers``) and the evaluators."""
        cpus = int(ray.cluster_resources().get("CPU", 1))
        n = max(1, min(self.cfg.workers, cpus, len(self.fits)))
        self.learners = [
            LearnerActor.options(scheduling_strategy="SPREAD").remote(self.acfg) for _ in range(n)
        ]
        self.evaluators = EvaluatorPool.start(n, "LunarLander-v3")
        self.held = [set() for _ in self.learners]
        self.idle = list(range(n))
        self.ahead = 2 * n + 2

    def stop(self) -> None:
        for actor in [*self.learners, *self.experts.values()]:
            ray.kill(actor)
        if self.evaluators is not None:
            self.evaluators.kill()

    def run(self) -> dict[PointKey, PointResult]:
        """Record what is complete, submit what can start, wait for one task to complete;
        until every point is recorded. Returns what is kept of each point."""
        while True:
            waiting = self.record()
            self.submit()
            wait_on = [*self.attacking, *self.fitting, *self.evaluating, *waiting]
            if not wait_on:
                left = len(self.to_record) + len(self.queue) + len(self.attacked)
                if left or self.to_start:  # pragma: no cover - a bug
                    raise RuntimeError(
                        f"the sweep's scheduler has nothing to wait for but {left} items left"
                    )
                return self.results
            ref = ray.wait(wait_on, num_returns=1)[0][0]
            self.complete(ref)

    # --- the events

    def submit(self) -> None:
        """Start the next seed's expert when it is due (its pool and every attack of the
        seed), then each waiting fit on a free learner actor."""
        if self.to_start and not self.experts and len(self.point_refs) < self.ahead:
            self._start_expert()
        while self.idle and self.queue:
            i = self.idle.pop(0)
            self._fit(i, self._pick(i))

    def complete(self, ref: Ref) -> None:
        """A finished task: a point's attack, a learner's fit or an evaluation."""
        if ref in self.attacking:
            self._attacked(self.attacking.pop(ref))
        elif ref in self.fitting:
            i, task = self.fitting.pop(ref)
            self._fitted(i, task, ray.get(ref))
        elif ref in self.evaluating:
            self._evaluated(ref, self.evaluating.pop(ref))

    def record(self) -> list[Ref]:
        """Record every evaluated point whose seed's pool and trusted set are at hand (those
        first, once per seed); returns the pool and trusted-set references the others wait
        for."""
        waiting: list[Ref] = []
        for key in list(self.to_record):
            seed = key.seed
            if self.recorder is not None and seed not in self.recorded_seeds:
                refs = self._seed_refs(seed)
                ready, _ = ray.wait(refs, num_returns=2, timeout=0)
                if len(ready) < 2:
                    waiting += [r for r in refs if r not in ready and r not in waiting]
                    continue
                self._record_pool(seed, refs)
            self._record_point(key)
        return waiting

    # --- submitting

    def _start_expert(self) -> None:
        """The next seed's expert: its clean pool (for the recording) and every attack of
        the seed, in job order; the seed's fits but the oracle's join the queue."""
        seed = self.to_start.pop(0)
        e = ExpertActor.options(scheduling_strategy="SPREAD").remote(self.acfg)
        self.experts[seed] = e
        ready = e.setup.remote(seed)
        if self.recorder is not None and seed not in self.recorded_seeds:
            self.pool_ref[seed] = e.pool_trajectories.remote()
        mine = [job for job in self.jobs if job.seed == seed]
        self.attacks_left[seed] = len(mine)
        for job in mine:
            key = job.key
            d, m = e.attacked.options(num_returns=2).remote(
                key.sigma, key.attack, point_entropy(key), ready
            )
            self.attacking[d] = key
            self.point_refs[key] = (d, m)
        self.queue.extend(f for f in self.fits if f.key.seed == seed and f.learner != "oracle")

    def _pick(self, i: int) -> FitTask:
        """The next fit for learner i (the queue is not empty): one of a seed it holds, else
        of a seed no learner holds yet, else the first waiting (a fresh learner per seed is
        built once per actor)."""
        anyone = set().union(*self.held)
        for want in (lambda s: s in self.held[i], lambda s: s not in anyone):
            for n, f in enumerate(self.queue):
                if want(f.key.seed):
                    return self.queue.pop(n)
        return self.queue.pop(0)

    def _fit(self, i: int, task: FitTask) -> None:
        """``task`` on learner actor i; from the actor that builds the seed's fresh learner
        anyway, the seed's trusted set for the recording."""
        key, name = task
        if name != "no-defence":  # the variants that build the seed's fresh learner
            self.held[i].add(key.seed)
        oracle = self.oracle_of.get(key) if name == "oracle" else None
        demos = self.point_refs[key][0]
        ref = self.learners[i].sweep_fit.remote(key.seed, name, demos, oracle)
        self.fitting[ref] = (i, task)
        if (
            name != "no-defence"
            and self.recorder is not None
            and key.seed not in self.recorded_seeds
            and key.seed not in self.trusted_ref
        ):
            self.trusted_ref[key.seed] = self.learners[i].sweep_trusted.remote(key.seed)

    # --- completing

    def _attacked(self, key: PointKey) -> None:
        """A point's demonstrations and modifications are at hand (and the oracle's
        decisions, the referee's, can be made); the seed's expert stops after its last."""
        demos, mods = ray.get(list(self.point_refs[key]))
        self.attacked[key] = AttackedPoint(demos, mods)
        if key in self.waiting_oracle:  # the referee's decisions, from the ground truth
            self.oracle_of[key] = oracle_decisions(demos, mods, self.acfg.learner)
            self.queue.append(FitTask(key, "oracle"))
        self._maybe_complete(key)
        self.attacks_left[key.seed] -= 1
        if self.attacks_left[key.seed] == 0:  # the seed's expert is done (its pool too)
            ray.kill(self.experts.pop(key.seed))

    def _fitted(self, i: int, task: FitTask, fit: LearnerFit) -> None:
        """A learner's fit is done: the actor is free, the policy goes to an evaluator."""
        assert self.evaluators is not None
        self.idle.append(i)
        seed = task.key.seed
        self.fits_left[seed] -= 1
        self._forget_done(seed)
        ref = self.evaluators.evaluate(
            fit.weights,
            sweep_eval_seeds(seed, self.cfg.n_eval),
            match=match_of(task.key),
            round=0,
            learner=task.learner,
        )
        self.evaluating[ref] = _Evaluating(task, fit.decisions, fit.seconds)

    def _evaluated(self, ref: Ref, ev: _Evaluating) -> None:
        """A variant is evaluated; ``trusted-only``'s result stands at every point of its
        seed that has it (no time spent at the others)."""
        assert self.evaluators is not None
        self.evaluators.release(ref)
        evaluation: Evaluation = ray.get(ref)
        episodes = evaluation.episodes
        stats = EvalStats.from_returns(
            [ep.ret for ep in episodes],
            [ep.seed for ep in episodes],
            [ep.length for ep in episodes],
        )
        key, name = ev.task
        fit = SweepFit(name, stats, episodes, ev.decisions, ev.fit_seconds + evaluation.seconds)
        if name == "trusted-only":  # the same learner and evaluation at every sigma
            at = [job.key for job in self.jobs if job.seed == key.seed and name in job.learners]
        else:
            at = [key]
        for k in at:
            self.done[FitTask(k, name)] = fit if k == key else fit.repeated()
            self.need[k].discard(name)
            self._maybe_complete(k)
            self.bar.update(1)

    def _maybe_complete(self, key: PointKey) -> None:
        """A point attacked and every variant of it evaluated is to be recorded."""
        if not self.need[key] and key in self.attacked and key not in self.to_record:
            self.to_record.append(key)

    def _forget_done(self, seed: int) -> None:
        """Once a seed's fits are done (and its trusted set is recorded), the learners drop
        its fresh learner."""
        if self.fits_left[seed] or (self.recorder is not None and seed not in self.recorded_seeds):
            return
        for i, h in enumerate(self.held):
            if seed in h:
                self.learners[i].forget.remote(seed)
                h.discard(seed)

    # --- recording

    def _seed_refs(self, seed: int) -> list[Ref]:
        """The pool and trusted set of ``seed`` for the recording (the trusted set is asked
        of a learner that built the seed's fresh learner, else of any)."""
        if seed not in self.trusted_ref:
            i = next((j for j, h in enumerate(self.held) if seed in h), 0)
            self.held[i].add(seed)
            self.trusted_ref[seed] = self.learners[i].sweep_trusted.remote(seed)
        return [self.pool_ref[seed], self.trusted_ref[seed]]

    def _record_pool(self, seed: int, refs: list[Ref]) -> None:
        """The seed's clean pool and trusted set, before its first point."""
        assert self.recorder is not None
        pool, trusted = ray.get(refs)
        self.recorder.pool(seed, pool, trusted)
        self.recorded_seeds.add(seed)
        del self.pool_ref[seed], self.trusted_ref[seed]
        self._forget_done(seed)

    def _record_point(self, key: PointKey) -> None:
        """A point to the recorder; its demonstrations, episodes and decisions are dropped,
        what the outputs need of it kept."""
        point = self.attacked.pop(key)
        fits = [self.done.pop(FitTask(key, name)) for name in self.learners_of[key]]
        if self.recorder is not None:
            self.recorder.point(key, point, fits)
        self.results[key] = compact(key, point, fits)
        self.to_record.remove(key)
        del self.point_refs[key]
