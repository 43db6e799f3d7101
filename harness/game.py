"""One match of the expert-vs-learner game, as a step machine driven by the tournament.

A match is R rounds. In round r:

1. the expert strategy picks sigma_adv from the history; the :class:`ExpertActor` sends a
   batch of demonstrations, the fraction sigma_adv modified (the learner is not told
   which: the modifications travel as a separate object to the referee only);
2. the learner strategy picks threshold scales from the history; the :class:`LearnerActor`
   sets o_Thr, f_Thr = scale x its clean default, accepts/rejects partitions and updates
   its chained policy;
3. an evaluator rolls the policy out on seeded episodes (the same seeds for every match);
4. the referee (:func:`components.game_rules.referee`) declares the winner;
5. both strategies see the outcome (the expert only the learner's reward in the
   ``reward_only`` variant), and the recorder writes everything.

Steps 1-2 are submitted together as a chain of dependent Ray calls; step 3 is submitted
when the policy's weights exist, to the least busy evaluator. (An actor runs the tasks of
one caller in submission order, so an evaluation submitted early, still waiting for its
weights, would hold up every evaluation queued behind it on that evaluator, and in a
cluster that lost a node, deadlock the matches that wait for a CPU.)
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

import numpy as np
import ray

from components.evaluation import eval_seeds
from components.game_rules import referee
from components.strategies import (
    ExpertView,
    LearnerView,
    make_expert_strategy,
    make_learner_strategy,
)
from components.types import RoundOutcome

__all__ = ["Match", "match_id"]


def match_id(expert: str, learner: str, seed: int) -> str:
    return f"{expert}-vs-{learner}-seed{seed}"


def _tag(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


@dataclasses.dataclass
class _Pending:
    sigma: float
    o_scale: float
    f_scale: float
    demos: Any
    mods: Any
    info: Any
    weights: Any
    episodes: Any


class Match:
    """State of one match; its actors live only while the match runs."""

    def __init__(self, cfg, expert: str, learner: str, seed: int) -> None:
        self.cfg = cfg
        self.expert_name = expert
        self.learner_name = learner
        self.seed = int(seed)
        self.id = match_id(expert, learner, seed)
        kw = {"sigma": cfg.fixed_sigma} if expert == "fixed" else {}
        self.expert_strategy = make_expert_strategy(expert, **kw)
        self.learner_strategy = make_learner_strategy(learner)
        self.rng = np.random.default_rng([self.seed, _tag(self.id)])
        self.round = 0
        self.history: list[dict[str, Any]] = []
        self.expert_actor = None
        self.learner_actor = None
        self.pending: _Pending | None = None
        self.choice: tuple[float, float, float] | None = None
        self.kept: list[tuple[Any, Any]] = []
        """(demos, decisions) of every completed round: what a new learner actor re-learns."""
        self.outcomes: list[RoundOutcome] = []
        self.node_ref = None
        self.expert_ready = self.learner_ready = None
        self.node = ""

    @property
    def done(self) -> bool:
        return self.round >= self.cfg.rounds

    def start(self, slot: tuple[Any, Any]) -> None:
        """Take a (expert actor, learner actor) slot and set both up for this match; after
        a fault or on ``--resume`` the learner re-learns the completed rounds first."""
        self.expert_actor, self.learner_actor = slot
        self.expert_ready = self.expert_actor.setup.remote(self.seed)
        self.node_ref = self.learner_ready = self.learner_actor.setup.remote(self.seed)
        if self.kept:
            self.learner_ready = self.learner_actor.restore.remote(self.kept)

    def replay(self, record) -> None:
        """Rebuild the state after the completed rounds of a recording (``--resume``): the
        strategies make their choices again (they must equal the recorded ones) and see
        the recorded outcomes; the learner's data are kept for :meth:`start`."""
        for rr in record.rounds:
            o = rr.outcome
            sigma, o_scale, f_scale = self._choose()
            if sigma != o.sigma or (o_scale == float("inf")) != (o.o_thr == float("inf")):
                raise ValueError(
                    f"cannot resume match {self.id}: round {o.round} chose sigma {sigma:g} but the "
                    f"recording holds {o.sigma:g}; the recording was made by another version or config")
            n = len(rr.decisions)
            accepted = sum(d.accepted for d in rr.decisions) / max(1, n)
            self._advance(sigma, o_scale, f_scale, o.o_thr, o.f_thr, o.winner, o.n_modified,
                          o.n_modified_accepted, accepted, o.mean_reward, rr.returns)
            self.kept.append((rr.demos, rr.decisions))
        self.choice = None

    def _choose(self) -> tuple[float, float, float]:
        if self.choice is None:
            sigma = float(self.expert_strategy.choose(self.rng))
            o_scale, f_scale = (float(x) for x in self.learner_strategy.choose(self.rng))
            self.choice = (sigma, o_scale, f_scale)
        return self.choice

    def submit_round(self) -> Any:
        """Submit the expert -> learner chain of the next round; returns the policy weights
        to wait for (then :meth:`submit_eval`). The strategies choose once per round: a
        round submitted again after a fault reuses their choice."""
        r = self.round
        sigma, o_scale, f_scale = self._choose()
        demos, mods = self.expert_actor.batch.options(num_returns=2).remote(
            r, sigma, ready=self.expert_ready)
        info, weights = self.learner_actor.play.options(num_returns=2).remote(
            r, demos, o_scale, f_scale, self.id, ready=self.learner_ready)
        self.pending = _Pending(sigma, o_scale, f_scale, demos, mods, info, weights, None)
        return weights

    def submit_eval(self, evaluator) -> Any:
        """Evaluate the round's policy, once its weights exist; returns the episodes to
        wait for (then :meth:`complete_round`)."""
        p = self.pending
        assert p is not None and p.episodes is None
        seeds = eval_seeds(self.cfg.n_eval, offset=self.round * self.cfg.n_eval)
        p.episodes = evaluator.evaluate.remote(p.weights, seeds)
        return p.episodes

    @property
    def evaluating(self) -> bool:
        return self.pending is not None and self.pending.episodes is not None

    def abandon(self) -> tuple[Any, Any]:
        """Drop the round in flight and the slot's actors (one of them died); returns the
        dead slot for the caller to kill. The round is submitted again on a new slot."""
        self.pending = None
        slot = (self.expert_actor, self.learner_actor)
        self.expert_actor = self.learner_actor = None
        self.node_ref = None
        return slot

    def complete_round(self, recorder=None) -> dict[str, Any]:
        """Referee the finished round, update both strategies, hand records to the recorder.

        Raises the Ray error of a dead actor or lost object (the round then changes
        nothing: call :meth:`abandon` and submit it again)."""
        p = self.pending
        assert p is not None
        info, mods, episodes, demos = ray.get([p.info, p.mods, p.episodes, p.demos])
        pool = None
        if recorder is not None and self.round == 0:
            # the match's data sets, from the actors that just played (recorded before round 0)
            pool = ray.get([self.expert_actor.pool_trajectories.remote(),
                            self.learner_actor.trusted_set.remote()])
        verdict = referee([], mods, info["decisions"])
        rets = [float(e["ret"]) for e in episodes]
        row = self._advance(p.sigma, p.o_scale, p.f_scale, info["o_thr"], info["f_thr"],
                            verdict.winner, verdict.n_modified, verdict.n_modified_accepted,
                            info["accepted_fraction"], float(np.mean(rets)), rets)
        self.kept.append((demos, info["decisions"]))
        acks = []
        recorded = None
        if recorder is not None:
            # values, not references: the recorder never depends on another node's objects
            if pool is not None:
                acks.append(recorder.pool.remote(pool[0], pool[1], self.id))
            recorded = recorder.round.remote(self.id, row["round"], demos, mods, info, episodes,
                                             self.outcomes[-1], self.learner_name)
            acks.append(recorded)
        self.pending = None
        self.choice = None
        # ``recorded`` resolves once the round is flushed to the file (it survives a kill -9)
        return {"row": row, "acks": acks, "recorded": recorded}

    def _advance(self, sigma, o_scale, f_scale, o_thr, f_thr, winner, n_modified,
                 n_modified_accepted, accepted_fraction, mean_reward, returns) -> dict[str, Any]:
        """Both strategies see the outcome of the current round; the round is done."""
        outcome = RoundOutcome(
            match=self.id, round=self.round, sigma=sigma, o_thr=o_thr, f_thr=f_thr,
            n_demos=self.cfg.n_demos, n_modified=n_modified,
            n_modified_accepted=n_modified_accepted, winner=winner, mean_reward=mean_reward,
        )
        self.expert_strategy.update(ExpertView(
            round=self.round, sigma=sigma,
            winner=None if self.cfg.reward_only else winner, learner_reward=mean_reward))
        self.learner_strategy.update(LearnerView(
            round=self.round, o_scale=o_scale, f_scale=f_scale, winner=winner,
            reward=mean_reward, accepted_fraction=accepted_fraction))
        row = {
            "round": self.round, "sigma": sigma, "o_scale": o_scale, "f_scale": f_scale,
            "o_thr": o_thr, "f_thr": f_thr, "winner": winner,
            "n_modified": n_modified, "n_modified_accepted": n_modified_accepted,
            "accepted_fraction": accepted_fraction, "mean_reward": mean_reward,
            "returns": list(returns),
        }
        self.history.append(row)
        self.outcomes.append(outcome)
        self.round += 1
        return row

    def stop(self) -> tuple[Any, Any]:
        """Release the actor slot (returned for the next match)."""
        self.node = ray.get(self.node_ref) if self.node_ref is not None else self.node
        slot = (self.expert_actor, self.learner_actor)
        self.expert_actor = self.learner_actor = None
        self.kept = []
        return slot

    def summary(self) -> dict[str, Any]:
        rewards = [h["mean_reward"] for h in self.history]
        return {
            "match": self.id, "expert": self.expert_name, "learner": self.learner_name,
            "seed": self.seed, "node": self.node, "rounds": self.history,
            "mean_reward": float(np.mean(rewards)) if rewards else float("nan"),
            "expert_win_rate": float(np.mean([h["winner"] == "expert" for h in self.history]))
            if self.history else float("nan"),
        }
