"""The evaluator actors of a run and the pool that hands each evaluation to the least busy.

A run (a tournament or a sweep) starts one :class:`EvaluatorPool`: its evaluators live on
the driver's node, so they survive the loss of any other node, and Ray restarts one whose
process dies and retries its evaluation. An evaluation is submitted once the policy's
weights exist, to the evaluator with the fewest evaluations in flight (an actor runs the
tasks of one caller in order, so an evaluation queued behind a slow one waits). As with
Ray's ``ActorPool``, the pool returns plain object refs, which the driver waits on together
with its other refs; unlike it, the pool never holds a result back.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import ray
from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

from components.actor_records import Evaluation
from components.env import rollout
from components.policies import PolicyWeights
from components.types import EvalEpisode
from harness.distributed.workers import one_thread

__all__ = ["EvaluatorActor", "EvaluatorPool"]


@ray.remote(num_cpus=0, max_restarts=-1, max_task_retries=-1)
class EvaluatorActor:
    """Rolls out chained policies on seeded evaluation episodes (restartable, retried)."""

    def __init__(self, env_id: str) -> None:
        one_thread()
        self.env_id = env_id

    def evaluate(
        self,
        weights: PolicyWeights,
        seeds: Sequence[int],
        *,
        match: str = "",
        round: int = 0,
        learner: str = "",
    ) -> Evaluation:
        """Episodes of the policy given by ``weights`` (a chained policy's, a single MLP's
        or the certified baseline's vote: each record rebuilds its own policy), labelled
        with the ``match``, ``round`` and ``learner`` they evaluate, and the seconds taken."""
        t0 = time.perf_counter()
        eps = rollout(weights.policy(), seeds, source="eval", env_id=self.env_id)
        episodes = [
            EvalEpisode(
                match=match,
                round=round,
                learner=learner,
                seed=t.seed,
                ret=t.ret,
                length=len(t),
                x=t.obs[:, 0],
                y=t.obs[:, 1],
            )
            for t in eps
        ]
        return Evaluation(episodes=tuple(episodes), seconds=time.perf_counter() - t0)


class EvaluatorPool:
    """The run's evaluator actors; each evaluation goes to the least busy one."""

    def __init__(self, actors: Sequence[Any]) -> None:
        self.actors = list(actors)
        self._busy = [0] * len(self.actors)
        self._of: dict[Any, int] = {}

    @classmethod
    def start(cls, n: int, env_id: str) -> EvaluatorPool:
        """``n`` evaluators on the driver's node (Ray must be up)."""
        node = ray.get_runtime_context().get_node_id()
        pin = NodeAffinitySchedulingStrategy(node_id=node, soft=False)
        return cls(
            [EvaluatorActor.options(scheduling_strategy=pin).remote(env_id) for _ in range(n)]
        )

    def submit(self, call: Callable[[Any], Any]) -> Any:
        """``call(evaluator)`` on the least busy evaluator (the first of the least busy);
        returns its ref, which counts as in flight until :meth:`release`."""
        i = min(range(len(self.actors)), key=lambda k: (self._busy[k], k))
        self._busy[i] += 1
        ref = call(self.actors[i])
        self._of[ref] = i
        return ref

    def evaluate(self, weights: Any, seeds: Sequence[int], **labels: Any) -> Any:
        """:meth:`EvaluatorActor.evaluate` on the least busy evaluator; returns its ref.
        ``weights``: a :class:`~components.policies.PolicyWeights` or a ref to one."""
        return self.submit(lambda actor: actor.evaluate.remote(weights, seeds, **labels))

    def release(self, ref: Any) -> None:
        """The evaluation of ``ref`` is over (its result arrived, or it was dropped)."""
        i = self._of.pop(ref, None)
        if i is not None:
            self._busy[i] -= 1

    def kill(self) -> None:
        for actor in self.actors:
            ray.kill(actor)
