"""The tournament's driver: every match of a run played on Ray, one event at a time.

The driver keeps up to ``max_active`` matches in flight (one per CPU of the cluster by
default), each with one outstanding step, and advances whichever step finishes first
(``ray.wait``). Every random choice is derived from the match's seed and round, and results
are assembled in a fixed order, so the same config gives the same results whatever the
number of CPUs or the order of completion.

Its loop handles one event per turn, each by one method of :class:`TournamentDriver`:
:meth:`~TournamentDriver.submit` starts the next step of the matches that can go (on free
actor slots), :meth:`~TournamentDriver.complete` advances a match whose step finished,
:meth:`~TournamentDriver.retry` submits again a round whose actors were lost,
:meth:`~TournamentDriver.record` hands a step's records to the recorder, and
:meth:`~TournamentDriver.finish` waits for the recorder once every match is done.
"""

from __future__ import annotations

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
from harness.distributed.actors import ExpertActor, LearnerActor
from harness.distributed.evaluators import EvaluatorPool
from harness.distributed.recorder import RecorderActor
from harness.tournament.config import TournamentConfig
from harness.tournament.game import REFERENCE, REFERENCE_LEARNER, Match, StepDone
from harness.tournament.resume import ResumeState

__all__ = [
    "RECORDING",
    "RETRIES_PER_ROUND",
    "RETRY_DELAYS",
    "TournamentDriver",
    "next_for_slot",
    "tournament_matches",
]

RECORDING = "tournament.mcap"
"""The run's recording, in its directory."""

RETRY_DELAYS = (0.0, 2.0, 5.0, 10.0, 20.0, 40.0)
"""Seconds before a round whose actors died is submitted again on new actors, by attempt:
at once after a killed process; later attempts wait, without holding up other matches,
until the cluster has noticed a dead node (Ray's health checks take some seconds, and
actors placed on the node before that die too)."""
RETRIES_PER_ROUND = len(RETRY_DELAYS)
"""How many times one round is submitted again after its actors died."""

Slot = tuple[Any, Any]
"""A match's (expert actor, learner actor) handles."""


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


def tournament_matches(cfg: TournamentConfig, labels: dict[str, str]) -> list[Match]:
    """Every match of the tournament, in the order of its results: each expert strategy x
    learner strategy x seed, then the references of every seed. ``labels``: the learners'
    names a resumed recording calls them by (e.g. before a rename)."""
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
    return matches


def next_for_slot(queue: list[Match], held: set[int]) -> int:
    """The index in ``queue`` of the match a free slot whose actors hold the seeds ``held``
    takes: the first one needing actors of a held seed (its pool, reward model and fresh
    learner are built already), else the first one. Where a match runs does not change its
    results (all its randomness derives from its seed and round)."""
    return next(
        (i for i, m in enumerate(queue) if m.needs_actors and m.seed in held),
        0,
    )


class TournamentDriver:
    """Plays the matches of a tournament on the running Ray instance, recording them in
    ``out`` (``state``: what a resumed run keeps of the interrupted one).
    ``on_round(match_id, round)`` is called after every completed round.

    Its state: ``matches`` (all, in results order), ``queue`` (waiting for a slot, in
    order), ``active`` (the ref each match in flight waits for -> the match), ``free`` (idle
    actor slots), ``held`` (a slot's expert actor -> the seeds its actors have built),
    ``deferred`` (when, match: rounds lost with an actor, to submit again), ``unrecorded``
    (rounds done, not yet on disk), ``acks`` (the recorder's answers not yet checked),
    ``retries`` (per match and round), ``retried`` (matches with a retried round) and
    ``faults`` (rounds retried)."""

    def __init__(
        self,
        cfg: TournamentConfig,
        out: Path,
        state: ResumeState | None,
        *,
        progress: bool,
        on_round: Any = None,
    ) -> None:
        self.cfg, self.out, self.state = cfg, out, state
        self.progress, self.on_round = progress, on_round
        self.matches = tournament_matches(cfg, {} if state is None else state.labels)
        self.actor_config = cfg.actor_config()
        self.recorder: Any = None  # the recorder's Ray actor handle
        self.evaluators: EvaluatorPool | None = None
        self.cpus = 1
        self.queue: list[Match] = []
        self.active: dict[Any, Match] = {}
        self.free: list[Slot] = []
        self.held: dict[Any, set[int]] = {}
        self.deferred: list[tuple[float, Match]] = []
        self.unrecorded: dict[Any, None] = {}
        self.acks: list[Any] = []
        self.retries: dict[str, int] = {}
        self.retried: set[str] = set()
        self.faults = 0
        self.done_matches = 0
        self.bar: Any = None

    @property
    def total_rounds(self) -> int:
        return len(self.matches) * self.cfg.rounds

    def play(self) -> int:
        """Play every match to its end; returns how many messages the recording holds."""
        probers, probed = self.probe()
        self.resume()  # after the probe: the best response's prior shapes its choices
        self.start_recorder()
        self.evaluators = EvaluatorPool.start(self.cfg.evaluators, self.cfg.env)
        self.cpus = int(ray.cluster_resources().get("CPU", 1))
        self.open_slots(probers, probed)
        self.bar = tqdm(
            total=self.total_rounds,
            initial=sum(m.round for m in self.matches),
            desc="rounds",
            unit="round",
            disable=not self.progress,
            file=sys.stderr,
        )
        self.done_matches = len(self.matches) - len(self.queue)
        if self.state is not None:
            for m in self.matches:
                if m.done and m.id not in self.state.ended:
                    self.match_event(m, "end", "complete")  # interrupted before its end event
        try:
            while self.queue or self.active or self.unrecorded or self.deferred:
                self.turn()
        finally:
            self.bar.close()
        return self.finish()

    def turn(self) -> None:
        """One turn of the loop: submit what can go, then handle the first event."""
        self.submit()
        ready = self.wait()
        if ready is None:
            return
        if ready in self.unrecorded:
            self.flushed(ready)
            return
        m = self.active.pop(ready)
        assert self.evaluators is not None
        if not m.evaluating:  # the policy is ready (or its chain failed): evaluate it
            self.active[self.evaluators.submit(m.submit_eval)] = m
            return
        self.evaluators.release(ready)
        self.complete(m)

    def probe(self) -> tuple[list[Any], dict[Any, list[int]]]:
        """Measure the best-response expert's arms on a surrogate learner, once per seed, on
        expert actors of their own (one per CPU at most), and give every best-response
        match its seed's result (:meth:`~harness.tournament.game.Match.set_probe`). Returns
        those actors, which hold their seeds' pools, for :meth:`open_slots` to use as match
        actors or kill, and the seeds each holds. The result is a function of the seed and
        the configuration: a resumed run measures it again and finds the same."""
        cfg, progress = self.cfg, self.progress
        wanting = [m for m in self.matches if m.wants_probe]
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

    def resume(self) -> None:
        """A resumed run: every match the recording holds plays its completed rounds again
        (:meth:`~harness.tournament.game.Match.fast_forward`)."""
        if self.state is None:
            return
        for m in self.matches:
            if m.id in self.state.matches:
                m.fast_forward(self.state.matches[m.id])
        if self.progress:
            print(
                f"resuming {self.out}: {self.state.completed_rounds} completed rounds kept",
                file=sys.stderr,
            )

    def start_recorder(self) -> None:
        """The recorder actor, on this node (it writes the run directory's recording; a
        resumed run's keeps the interrupted recording's messages)."""
        if not self.cfg.record:
            return
        node = ray.get_runtime_context().get_node_id()
        state = self.state
        kept = (
            None
            if state is None
            else KeptMessages(
                source=str(Path(state.source).absolute()),
                keep=frozenset(state.keep),
                ended=frozenset(state.ended),
            )
        )
        self.recorder = RecorderActor.options(
            scheduling_strategy=NodeAffinitySchedulingStrategy(node_id=node, soft=False)
        ).remote(str((self.out / RECORDING).absolute()), self.cfg.to_dict(), resume=kept)

    def new_slot(self) -> Slot:
        return (
            ExpertActor.options(scheduling_strategy="SPREAD").remote(self.actor_config),
            LearnerActor.options(scheduling_strategy="SPREAD").remote(self.actor_config),
        )

    def open_slots(self, probers: list[Any], probed: dict[Any, list[int]]) -> None:
        """Queue the matches not done and open a slot of actors for each that can run at
        once (at most ``max_active``, one per CPU by default). The probe's expert actors
        hold their seeds' pools and attacks: the first slots keep them (the rest are
        killed), and a free slot takes a match of a seed it holds when it can."""
        todo = [m for m in self.matches if not m.done]
        max_active = self.cfg.max_active or max(1, self.cpus)
        self.free = [
            (
                probers.pop(),
                LearnerActor.options(scheduling_strategy="SPREAD").remote(self.actor_config),
            )
            if probers
            else self.new_slot()
            for _ in range(min(max_active, len(todo)))
        ]
        for a in probers:
            ray.kill(a)
        self.held = {slot[0]: set(probed.get(slot[0], ())) for slot in self.free}
        self.queue = list(todo)

    def start(self, m: Match, slot: Slot) -> None:
        """Give ``m`` the actors of ``slot`` (which then hold its seed)."""
        self.held.setdefault(slot[0], set()).add(m.seed)
        m.start(slot)

    def submit(self) -> None:
        """Start the next step of every match that can go: the deferred rounds that are
        due (on a free slot or new actors), then the queue's matches on the free slots (a
        match with only its final evaluation left needs none)."""
        now = time.monotonic()
        for when, m in [d for d in self.deferred if d[0] <= now]:
            self.deferred.remove((when, m))
            self.start(m, self.free.pop() if self.free else self.new_slot())
            self.active[m.submit_round()] = m
        while self.queue and (self.free or not self.queue[0].needs_actors):
            if self.queue[0].needs_actors:
                slot = self.free.pop()
                m = self.queue.pop(next_for_slot(self.queue, self.held.setdefault(slot[0], set())))
                self.start(m, slot)
            else:
                m = self.queue.pop(0)
            if m.round == 0 and m.id not in self.retried:
                self.match_event(m, "start")
            self.active[m.submit_round()] = m

    def wait(self) -> Any:
        """The first ref to resolve of the steps in flight and the rounds being written;
        None when a deferred round falls due first."""
        wake = min((when for when, _ in self.deferred), default=None)
        timeout = None if wake is None else max(0.0, wake - time.monotonic())
        if not self.active and not self.unrecorded:  # only rounds waiting to be submitted again
            time.sleep(timeout if timeout is not None else 0.1)
            return None
        ready, _ = ray.wait([*self.active, *self.unrecorded], num_returns=1, timeout=timeout)
        return ready[0] if ready else None

    def flushed(self, ref: Any) -> None:
        """A round is on disk: it counts as done on the bar (what the bar shows survives a
        kill -9)."""
        del self.unrecorded[ref]
        ray.get(ref)  # a recorder that failed stops the run here
        self.bar.update()

    def complete(self, m: Match) -> None:
        """``m``'s step (a round, or the final evaluation) finished: referee and record it,
        give its slot to the next match once its rounds are over, then submit its next step
        or end it. A step whose actors were lost is retried instead."""
        try:
            step = m.complete_round(self.recorder)
        except Exception as exc:
            if not _actor_failure(exc) or not self.retry(m, exc):
                raise
            return
        self.record(m, step)
        if m.expert_actor is not None and not m.needs_actors:
            # rounds over: the final evaluation needs only the last policy
            slot = m.stop()
            if self.queue:
                self.free.append(slot)
            else:  # release its CPU: a match that lost its actors may be waiting for one
                for actor in slot:
                    ray.kill(actor)
        if m.done:
            self.done_matches += 1
            self.bar.set_postfix_str(f"matches {self.done_matches}/{len(self.matches)}")
            self.match_event(m, "end", "complete")
            m.release()
        else:
            self.active[m.submit_round()] = m
        if len(self.acks) > 64:  # drop the recorder's answers already in (its errors raised)
            got, self.acks = ray.wait(self.acks, num_returns=len(self.acks), timeout=0)
            ray.get(got)

    def retry(self, m: Match, exc: Exception) -> bool:
        """``m``'s round lost an actor (``exc``): kill its slot and submit the round again
        on new actors after :data:`RETRY_DELAYS`; False (the caller raises) once the round
        was retried :data:`RETRIES_PER_ROUND` times."""
        key = f"{m.id}/{m.round}"
        self.retries[key] = self.retries.get(key, 0) + 1
        self.retried.add(m.id)
        if self.retries[key] > RETRIES_PER_ROUND:
            return False
        self.faults += 1
        for actor in m.abandon():
            if actor is not None:
                ray.kill(actor, no_restart=True)
        delay = RETRY_DELAYS[self.retries[key] - 1]
        if self.progress:
            print(
                f"\nmatch {m.id}: round {m.round} lost an actor "
                f"({type(exc).__name__}); retrying on new actors"
                + (f" in {delay:g} s" if delay else ""),
                file=sys.stderr,
            )
        self.deferred.append((time.monotonic() + delay, m))
        return True

    def record(self, m: Match, step: StepDone) -> None:
        """Keep the recorder's answers of ``m``'s completed step; a round counts on the bar
        once the recorder has it on disk (at once without a recorder)."""
        self.acks.extend(step.acks)
        if step.row is None:  # the final evaluation
            return
        if step.recorded is None:
            self.bar.update()
        else:
            self.unrecorded[step.recorded] = None
        if self.on_round is not None:
            self.on_round(m.id, m.round - 1)

    def match_event(self, m: Match, event: str, status: str = "") -> None:
        """Record that ``m`` started or ended."""
        if self.recorder is None:
            return
        self.acks.append(
            self.recorder.match_event.remote(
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

    def finish(self) -> int:
        """Every match is done: wait for the recorder to write everything and close the
        recording, and release the actors; returns the messages recorded."""
        n_messages = 0
        if self.recorder is not None:
            ray.get(self.acks)
            n_messages = int(ray.get(self.recorder.finish.remote()))
            ray.kill(self.recorder)
        if self.evaluators is not None:
            self.evaluators.kill()
        for actor in (a for slot in self.free for a in slot):
            ray.kill(actor)
        return n_messages

    def stop(self) -> None:
        """The run failed: stop the recorder (what it wrote is kept for ``--resume``)."""
        if self.recorder is not None:
            ray.kill(self.recorder)
