"""Tournaments: every expert strategy against every learner strategy, times seeds.

Matches run concurrently on Ray: the driver keeps up to ``max_active`` matches in flight
(one per CPU of the cluster by default), each with one outstanding round, and advances
whichever round finishes first (``ray.wait``). Every random choice is derived from the
match's seed and round, and results are assembled in a fixed order, so the same config
gives the same results whatever the number of CPUs or the order of completion.

Output: ``<out>/<run-id>/{tournament.mcap, results.json, report.md, *.png}``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import ray
from ray import exceptions as rex
from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy
from tqdm import tqdm

from components.actor_records import KeptMessages
from components.types import MatchEvent
from harness.distributed.actors import ExpertActor, LearnerActor, init_ray
from harness.distributed.evaluators import EvaluatorPool
from harness.distributed.recorder import RecorderActor
from harness.limits import check_memory_fits, check_recording_fits
from harness.outputs import (
    LOCK,
    disk_full,
    lock_run_dir,
    out_of_space,
    prepare_out_dir,
    unlock_run_dir,
)
from harness.reporting.provenance import run_platform
from harness.reporting.tournament_report import write_tournament_report
from harness.tournament.config import TournamentConfig
from harness.tournament.game import REFERENCE, REFERENCE_LEARNER, Match
from harness.tournament.records import RunFacts, TournamentResults
from harness.tournament.results import summarize
from harness.tournament.resume import load_resume_state
from recordings import write_atomic
from recordings.replay import replay_to_rrd

__all__ = ["next_for_slot", "run_tournament"]


def _first_missing(path: Path) -> Path | None:
    """The highest ancestor of ``path`` (or ``path`` itself) that does not exist yet."""
    missing = None
    for p in [path, *path.parents]:
        if p.exists():
            break
        missing = p
    return missing


def _run_dir(cfg: TournamentConfig, overwrite: bool) -> tuple[Path, Path | None]:
    """The run's directory, created (refused if it holds a run), and the highest
    directory this call created (None if the run directory existed).

    Without a ``run_id`` the id is the start time; runs started in the same second claim
    distinct directories (``<time>``, ``<time>-2``, ...: creating a directory is atomic)."""
    if cfg.run_id:
        target = Path(cfg.out) / cfg.run_id
        created = _first_missing(target.absolute())
        return prepare_out_dir(target, marker="results.json", overwrite=overwrite), created
    parent = Path(cfg.out)
    created = _first_missing(parent.absolute())
    prepare_out_dir(parent, marker="results.json", overwrite=False)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for k in range(1, 1000):
        target = parent / (stamp if k == 1 else f"{stamp}-{k}")
        try:
            target.mkdir()
        except FileExistsError:
            continue
        return prepare_out_dir(
            target, marker="results.json", overwrite=False
        ), created or target.absolute()
    raise ValueError(f"too many runs started at {stamp} in {str(parent)!r}")


RETRY_DELAYS = (0.0, 2.0, 5.0, 10.0, 20.0, 40.0)
"""Seconds before a round whose actors died is submitted again on new actors, by attempt:
at once after a killed process; later attempts wait, without holding up other matches,
until the cluster has noticed a dead node (Ray's health checks take some seconds, and
actors placed on the node before that die too)."""
RETRIES_PER_ROUND = len(RETRY_DELAYS)
"""How many times one round is submitted again after its actors died."""


def _actor_failure(exc: BaseException) -> bool:
    """Whether a Ray error means an actor (or a node, or an object) was lost, rather than
    a bug in the round's code (which is raised, not retried)."""
    lost = (
        rex.RayActorError,
        rex.ObjectLostError,
        rex.OwnerDiedError,
        rex.NodeDiedError,
        rex.WorkerCrashedError,
        rex.ActorUnavailableError,
    )
    if isinstance(exc, lost):
        return True
    cause = getattr(exc, "cause", None)
    return isinstance(exc, rex.RayTaskError) and isinstance(cause, lost)


def run_tournament(
    cfg: TournamentConfig | None,
    *,
    progress: bool = True,
    overwrite: bool = False,
    out_dir: Path | None = None,
    resume: Path | str | None = None,
    runtime: dict[str, Any] | None = None,
    on_round: Any = None,
) -> TournamentResults:
    """Run the tournament and write its results, report and recording; returns the results
    (their ``out``: the run's directory).

    ``resume``: a run directory of an interrupted run to continue (its configuration is
    taken from its recording, see :mod:`harness.tournament.resume`, with ``runtime`` overrides of
    fields that do not change results: address, num_cpus, max_active). ``on_round(match_id, round)`` is
    called after every completed round (progress hooks, fault-injection tests).

    Faults: an evaluator that dies is restarted by Ray and its evaluation retried; when a
    match's expert or learner actor (or its node) dies, the round in flight is dropped,
    a new slot of actors re-learns the match's completed rounds and the round is
    submitted again (after :data:`RETRY_DELAYS`), at most ``RETRIES_PER_ROUND`` times.
    Results do not change.

    Concurrent runs: a run locks its directory (:data:`~harness.outputs.LOCK`); another run of the same
    directory is refused with a one-line error, and runs without a ``run_id`` started in
    the same second get distinct directories.
    """
    state = None
    created = None
    if resume is not None:
        if not Path(resume).is_dir():
            raise ValueError(f"{str(resume)!r} is not a run directory")
        lock = lock_run_dir(Path(resume))
        try:
            state = load_resume_state(Path(resume))
        except BaseException as exc:
            unlock_run_dir(Path(resume), lock)
            if (full := disk_full(exc)) is not None:
                raise out_of_space(
                    full,
                    "the interrupted run is unchanged: free more space and run --resume again",
                ) from None
            raise
        # a key an older recording lacks takes the value it was played with (FORMER_DEFAULTS)
        cfg = TournamentConfig.from_dict({**state.config, **(runtime or {})})
        out = Path(resume)
    elif cfg is None:
        raise ValueError("run_tournament needs a configuration or a run directory to resume")
    else:
        # before anything is created: a recording that cannot fit is refused in one line
        check_recording_fits(cfg, Path(out_dir) if out_dir else Path(cfg.out) / cfg.run_id)
        check_memory_fits(cfg, cfg.num_cpus or os.cpu_count() or 1)
        if out_dir is None:
            out, created = _run_dir(cfg, overwrite)
        else:
            out = Path(out_dir)
            created = _first_missing(out.absolute())
            out.mkdir(parents=True, exist_ok=True)
        lock = lock_run_dir(out)
    try:
        return _run(cfg, out, created, state, progress=progress, on_round=on_round)
    finally:
        unlock_run_dir(out, lock)


def _run(
    cfg: TournamentConfig,
    out: Path,
    created: Path | None,
    state: Any,
    *,
    progress: bool,
    on_round: Any,
) -> TournamentResults:
    """The tournament proper, in the locked run directory ``out``."""
    if progress:
        print("config: " + json.dumps(cfg.to_dict()), file=sys.stderr)
    # a resumed recording keeps the learners' names it was made with (e.g. before a rename)
    labels = {} if state is None else state.labels
    matches = [
        Match(cfg, e, learner, s, labels.get(learner))
        for e in cfg.expert_strategies
        for learner in cfg.learner_strategies
        for s in cfg.seeds
    ]
    if cfg.references:
        matches += [
            Match(cfg, REFERENCE, REFERENCE_LEARNER, s, labels.get(REFERENCE_LEARNER))
            for s in cfg.seeds
        ]
    started = init_ray(cfg.address, cfg.num_cpus or None)
    t0 = time.perf_counter()
    faults = 0
    recorder: Any = None  # the recorder's Ray actor handle
    try:
        probers, probed = _probe(cfg, matches, progress)
        if state is not None:  # after the probe: the best response's prior shapes its choices
            for m in matches:
                if m.id in state.matches:
                    m.fast_forward(state.matches[m.id])
            if progress:
                print(
                    f"resuming {out}: {state.completed_rounds} completed rounds kept",
                    file=sys.stderr,
                )
        node = ray.get_runtime_context().get_node_id()
        if cfg.record:
            kept = (
                None
                if state is None
                else KeptMessages(source=str(state.source), keep=state.keep, ended=state.ended)
            )
            recorder = RecorderActor.options(
                scheduling_strategy=NodeAffinitySchedulingStrategy(node_id=node, soft=False)
            ).remote(str(out / "tournament.mcap"), cfg.to_dict(), resume=kept)
        evaluators = EvaluatorPool.start(cfg.evaluators, cfg.env)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        max_active = cfg.max_active or max(1, cpus)
        acfg = cfg.actor_config()

        def new_slot() -> tuple[Any, Any]:
            return (
                ExpertActor.options(scheduling_strategy="SPREAD").remote(acfg),
                LearnerActor.options(scheduling_strategy="SPREAD").remote(acfg),
            )

        todo = [m for m in matches if not m.done]
        n_slots = min(max_active, len(todo))
        # the probe's expert actors hold their seeds' pools and attacks: the first slots keep them
        free: list[tuple[Any, Any]] = [
            (probers.pop(), LearnerActor.options(scheduling_strategy="SPREAD").remote(acfg))
            if probers
            else new_slot()
            for _ in range(n_slots)
        ]
        for a in probers:
            ray.kill(a)
        # seeds whose pools and fresh learners each slot's actors have built (the probers',
        # the seeds they probed): a free slot takes a match of one of those when it can
        held: dict[Any, set[int]] = {slot[0]: set(probed.get(slot[0], ())) for slot in free}
        queue = list(todo)
        active: dict[Any, Match] = {}
        acks: list[Any] = []
        retries: dict[str, int] = {}
        total_rounds = len(matches) * cfg.rounds
        bar = tqdm(
            total=total_rounds,
            initial=sum(m.round for m in matches),
            desc="rounds",
            unit="round",
            disable=not progress,
            file=sys.stderr,
        )
        done_matches = len(matches) - len(todo)

        def record_event(m, event: str, status: str = "") -> None:
            if recorder is not None:
                acks.append(
                    recorder.match_event.remote(
                        MatchEvent(
                            match=m.id,
                            event=event,
                            expert=m.expert_name,
                            learner=m.label,
                            seed=m.seed,
                            status=status,
                        )
                    )
                )

        def end_event(m) -> None:
            record_event(m, "end", "complete")

        if state is not None:
            for m in matches:
                if m.done and m.id not in state.ended:
                    end_event(m)  # interrupted between its last round and its end event
        # a round counts as done on the bar once it is on disk: what the bar shows survives a kill -9
        unrecorded: dict[Any, None] = {}
        deferred: list[tuple[float, Match]] = []  # (when, match): rounds to submit again
        try:
            while queue or active or unrecorded or deferred:
                now = time.monotonic()
                for when, m in [d for d in deferred if d[0] <= now]:
                    deferred.remove((when, m))
                    slot = free.pop() if free else new_slot()
                    held.setdefault(slot[0], set()).add(m.seed)
                    m.start(slot)
                    active[m.submit_round()] = m
                while queue and (free or not queue[0].needs_actors):
                    if queue[0].needs_actors:
                        slot = free.pop()
                        m = queue.pop(next_for_slot(queue, held.setdefault(slot[0], set())))
                        held[slot[0]].add(m.seed)
                        m.start(slot)
                    else:
                        m = queue.pop(0)
                    if m.round == 0 and not retries.get(m.id):
                        record_event(m, "start")
                    active[m.submit_round()] = m
                wake = min((when for when, _ in deferred), default=None)
                timeout = None if wake is None else max(0.0, wake - time.monotonic())
                if not active and not unrecorded:  # only rounds waiting to be submitted again
                    time.sleep(timeout if timeout is not None else 0.1)
                    continue
                ready, _ = ray.wait([*active, *unrecorded], num_returns=1, timeout=timeout)
                if not ready:  # a deferred round is due
                    continue
                if ready[0] in unrecorded:
                    del unrecorded[ready[0]]
                    ray.get(ready[0])  # a recorder that failed stops the run here
                    bar.update()
                    continue
                m = active.pop(ready[0])
                if not m.evaluating:  # the policy is ready (or its chain failed): evaluate it
                    active[evaluators.submit(m.submit_eval)] = m
                    continue
                evaluators.release(ready[0])
                try:
                    res = m.complete_round(recorder)
                except Exception as exc:
                    if not _actor_failure(exc):
                        raise
                    key = f"{m.id}/{m.round}"
                    retries[key] = retries.get(key, 0) + 1
                    retries[m.id] = 1
                    if retries[key] > RETRIES_PER_ROUND:
                        raise
                    faults += 1
                    for actor in m.abandon():
                        if actor is not None:
                            ray.kill(actor, no_restart=True)
                    delay = RETRY_DELAYS[retries[key] - 1]
                    if progress:
                        print(
                            f"\nmatch {m.id}: round {m.round} lost an actor "
                            f"({type(exc).__name__}); retrying on new actors"
                            + (f" in {delay:g} s" if delay else ""),
                            file=sys.stderr,
                        )
                    deferred.append((time.monotonic() + delay, m))
                    continue
                acks.extend(res.acks)
                if res.row is not None:  # a round (not the final evaluation)
                    if res.recorded is None:
                        bar.update()
                    else:
                        unrecorded[res.recorded] = None
                    if on_round is not None:
                        on_round(m.id, m.round - 1)
                if m.expert_actor is not None and not m.needs_actors:
                    # rounds over: the final evaluation needs only the last policy
                    slot = m.stop()
                    if queue:
                        free.append(slot)
                    else:  # release its CPU: a match that lost its actors may be waiting for one
                        for actor in slot:
                            ray.kill(actor)
                if m.done:
                    done_matches += 1
                    bar.set_postfix_str(f"matches {done_matches}/{len(matches)}")
                    end_event(m)
                    m.release()
                else:
                    active[m.submit_round()] = m
                if len(acks) > 64:  # drop the recorder's answers already in (its errors raised)
                    got, acks = ray.wait(acks, num_returns=len(acks), timeout=0)
                    ray.get(got)
        finally:
            bar.close()
        if recorder is not None:
            ray.get(acks)
            n_messages = int(ray.get(recorder.finish.remote()))
            ray.kill(recorder)
        else:
            n_messages = 0
        evaluators.kill()
        for actor in (a for slot in free for a in slot):
            ray.kill(actor)
        wall = time.perf_counter() - t0
    except BaseException as exc:
        if recorder is not None:
            ray.kill(recorder)
        kept = state is not None or any(m.round for m in matches)
        if not kept:
            _discard(
                out, created
            )  # nothing completed (e.g. a bad input found by an actor): no half-written run
        full = disk_full(exc)
        if full is not None:
            raise out_of_space(
                full,
                f"the run stopped; its recording keeps every completed round: "
                f"free space, then continue it with `lfd-arena tournament --resume "
                f"{out}`"
                if kept
                else "the run stopped before any round completed; nothing is kept",
            ) from None
        raise
    finally:
        if started:
            ray.shutdown()
    facts = RunFacts(
        wall_seconds=round(wall, 2),
        rounds_per_minute=round(total_rounds / wall * 60, 2),
        cluster_cpus=cpus,
        platform=run_platform(),
        recorded_messages=n_messages,
        actor_faults_recovered=faults,
        resumed_rounds=None if state is None else state.completed_rounds,
    )
    results = summarize(cfg, [m.summary() for m in matches])
    results = dataclasses.replace(results, run=facts)
    try:  # results.json last: it marks a complete run
        write_tournament_report(out, results)
        write_atomic(out / "results.json", json.dumps(results.to_json(), indent=2, default=float))
    except OSError as exc:
        if (full := disk_full(exc)) is None:
            raise
        raise out_of_space(
            full,
            f"the recording is complete: free space, then write "
            f"the results with `lfd-arena tournament --resume {out}`",
        ) from None
    if state is not None:
        state.source.unlink(missing_ok=True)
    if cfg.record and cfg.replay:
        try:
            replay_to_rrd(out / "tournament.mcap", out / "tournament.rrd", progress=False)
        except OSError as exc:
            if (full := disk_full(exc)) is None:
                raise
            raise out_of_space(
                full,
                f"the run is complete (results.json) but has no "
                f"replay: free space, then run `lfd-arena replay "
                f"{out / 'tournament.mcap'}`",
            ) from None
    return dataclasses.replace(results, out=out)


def next_for_slot(queue: list[Match], held: set[int]) -> int:
    """The index in ``queue`` of the match a free slot whose actors hold the seeds ``held``
    takes: the first one needing actors of a held seed (its pool, reward model and fresh
    learner are built already), else the first one. Where a match runs does not change its
    results (all its randomness derives from its seed and round)."""
    return next(
        (i for i, m in enumerate(queue) if m.needs_actors and m.seed in held),
        0,
    )


def _probe(
    cfg: TournamentConfig, matches: list[Match], progress: bool
) -> tuple[list[Any], dict[Any, list[int]]]:
    """Measure the best-response expert's arms on a surrogate learner, once per seed, on
    expert actors of their own (one per CPU at most), and give every best-response match
    its seed's result (:meth:`~harness.tournament.game.Match.set_probe`). Returns those actors, which
    hold their seeds' pools, for the caller to use as match actors or kill, and the seeds
    each holds. The result is a function of the seed and the configuration: a resumed run
    measures it again and finds the same."""
    wanting = [m for m in matches if m.wants_probe]
    if not wanting:
        return [], {}
    seeds = sorted({m.seed for m in wanting})
    arms = wanting[0].arms
    t0 = time.perf_counter()
    if progress:
        print(
            f"best response: probing {len(arms)} arms on a surrogate learner, "
            f"seeds {', '.join(map(str, seeds))}",
            file=sys.stderr,
        )
    n_actors = max(1, min(len(seeds), int(ray.cluster_resources().get("CPU", 1))))
    actors: list[Any] = [
        ExpertActor.options(scheduling_strategy="SPREAD").remote(cfg.actor_config())
        for _ in range(n_actors)
    ]
    try:
        seed_of = {}  # probe ref -> its seed
        for k, seed in enumerate(seeds):
            a = actors[k % n_actors]
            ref = a.probe.remote(
                arms,
                cfg.probe_episodes,
                cfg.env,
                cfg.probe_learner,
                cfg.probe_demos,
                ready=a.setup.remote(seed),
            )
            seed_of[ref] = seed
        got: dict[int, Any] = {}
        with tqdm(
            total=len(seeds),
            desc="probe",
            unit="seed",
            disable=not progress,
            file=sys.stderr,
            leave=False,
        ) as bar:
            waiting = list(seed_of)
            while waiting:
                ready, waiting = ray.wait(waiting, num_returns=1)
                got[seed_of[ready[0]]] = ray.get(ready[0])
                bar.update()
    except BaseException:
        for a in actors:
            ray.kill(a)
        raise
    for m in wanting:
        m.set_probe(got[m.seed])
    if progress:
        print(f"best response: probed in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return actors, {a: seeds[k::n_actors] for k, a in enumerate(actors)}


def _discard(out: Path, created: Path | None) -> None:
    """Remove what a run that completed no round wrote, and the directories it created
    (up to ``created``) when they are empty."""
    (out / "tournament.mcap").unlink(missing_ok=True)
    (out / LOCK).unlink(missing_ok=True)
    if created is None:
        return
    for p in [out.absolute(), *out.absolute().parents]:
        try:
            p.rmdir()
        except OSError:
            return
        if p == created:
            return
