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

Steps 1-3 are submitted together as a chain of dependent Ray calls, so a match costs the
driver one ``ray.wait`` per round.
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
        self.node_ref = None
        self.node = ""

    @property
    def done(self) -> bool:
        return self.round >= self.cfg.rounds

    def start(self, slot: tuple[Any, Any]) -> None:
        """Take a (expert actor, learner actor) slot and set both up for this match."""
        self.expert_actor, self.learner_actor = slot
        self.expert_actor.setup.remote(self.seed)
        self.node_ref = self.learner_actor.setup.remote(self.seed)

    def submit_round(self, evaluator) -> Any:
        """Submit the expert -> learner -> evaluator chain of the next round; returns the
        object to wait for."""
        r = self.round
        sigma = float(self.expert_strategy.choose(self.rng))
        o_scale, f_scale = (float(x) for x in self.learner_strategy.choose(self.rng))
        demos, mods = self.expert_actor.batch.options(num_returns=2).remote(r, sigma)
        info, weights = self.learner_actor.play.options(num_returns=2).remote(
            r, demos, o_scale, f_scale, self.id)
        seeds = eval_seeds(self.cfg.n_eval, offset=r * self.cfg.n_eval)
        episodes = evaluator.evaluate.remote(weights, seeds)
        self.pending = _Pending(sigma, o_scale, f_scale, demos, mods, info, weights, episodes)
        return episodes

    def complete_round(self, recorder=None) -> dict[str, Any]:
        """Referee the finished round, update both strategies, hand records to the recorder."""
        p = self.pending
        assert p is not None
        info, mods, episodes = ray.get([p.info, p.mods, p.episodes])
        verdict = referee([], mods, info["decisions"])
        rets = np.array([e["ret"] for e in episodes])
        mean_reward = float(rets.mean())
        outcome = RoundOutcome(
            match=self.id, round=self.round, sigma=p.sigma, o_thr=info["o_thr"], f_thr=info["f_thr"],
            n_demos=self.cfg.n_demos, n_modified=verdict.n_modified,
            n_modified_accepted=verdict.n_modified_accepted, winner=verdict.winner,
            mean_reward=mean_reward,
        )
        self.expert_strategy.update(ExpertView(
            round=self.round, sigma=p.sigma,
            winner=None if self.cfg.reward_only else verdict.winner, learner_reward=mean_reward))
        self.learner_strategy.update(LearnerView(
            round=self.round, o_scale=p.o_scale, f_scale=p.f_scale, winner=verdict.winner,
            reward=mean_reward, accepted_fraction=info["accepted_fraction"]))
        row = {
            "round": self.round, "sigma": p.sigma, "o_scale": p.o_scale, "f_scale": p.f_scale,
            "o_thr": info["o_thr"], "f_thr": info["f_thr"], "winner": verdict.winner,
            "n_modified": verdict.n_modified, "n_modified_accepted": verdict.n_modified_accepted,
            "accepted_fraction": info["accepted_fraction"], "mean_reward": mean_reward,
            "returns": rets.tolist(),
        }
        self.history.append(row)
        ack = None
        if recorder is not None:
            ack = recorder.round.remote(self.id, self.round, p.demos, p.mods, p.info, p.episodes,
                                        outcome, self.learner_name)
        self.pending = None
        self.round += 1
        return {"row": row, "ack": ack}

    def stop(self) -> tuple[Any, Any]:
        """Release the actor slot (returned for the next match)."""
        self.node = ray.get(self.node_ref) if self.node_ref is not None else ""
        slot = (self.expert_actor, self.learner_actor)
        self.expert_actor = self.learner_actor = None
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
