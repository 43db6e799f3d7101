"""One match of the expert-vs-learner game, as a step machine driven by the tournament.

A match is R rounds. In round r:

1. the expert strategy picks sigma_adv (and, for the ``best`` expert, the attack) from the
   history; the :class:`ExpertActor` sends a batch of demonstrations, the fraction
   sigma_adv modified (the learner is not told which: the modifications travel as a
   separate object to the referee only);
2. with DAgger on (``dagger`` > 0), the :class:`LearnerActor` rolls out its current policy
   and the expert labels the visited states, lying on the fraction sigma_adv of the
   rollouts as it does on demonstrations;
3. the learner strategy picks threshold scales from the history; the learner sets o_Thr,
   f_Thr and the demonstration-level threshold = scale x its clean default, decides the
   round's demonstrations and labelled rollouts (and, re-deciding, every earlier one) and
   updates its chained policy;
4. an evaluator rolls the policy out on seeded episodes (the same seeds for every match);
5. the referee (:func:`components.referee.referee`) declares the winner;
6. both strategies see the outcome (the expert only the learner's reward in the
   ``reward_only`` variant), and the recorder writes everything.

After the last round the match's last policy is evaluated once more on ``n_final_eval``
episodes of seeds of the match's seed (the *final* evaluation, recorded as round R). A
*reference* match per seed (the clean expert, sigma 0, against ``accept-all``, the learner
that accepts every partition) also gives the trusted-only policy's final evaluation: the two
references of every seed.

A match's random stream (the strategies' draws) is seeded from its seed and a hash of its
id; the id names the learner strategy, by its name before any rename (:data:`RNG_NAMES`), so
that renaming a strategy changes no result.

Steps 1-3 are submitted together as a chain of dependent Ray calls; step 4 is submitted
when the policy's weights exist, to the least busy evaluator. (An actor runs the tasks of
one caller in submission order, so an evaluation submitted early, still waiting for its
weights, would hold up every evaluation queued behind it on that evaluator, and in a
cluster that lost a node, deadlock the matches that wait for a CPU.)
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
import ray

from components.actor_records import Evaluation, PlayedRound
from components.evaluation import eval_seeds
from components.referee import referee
from components.strategies import (
    RENAMED_LEARNER_STRATEGIES,
    BestResponse,
    make_expert_strategy,
    make_learner_strategy,
)
from components.types import RoundOutcome
from harness.seeds import eval_offset
from harness.tournament.game_round import RoundPlay
from harness.tournament.match_records import MatchSummary, Probe, RoundEntry

__all__ = [
    "REFERENCE",
    "REFERENCE_LEARNER",
    "RNG_NAMES",
    "Match",
    "StepDone",
    "final_seeds",
    "match_id",
    "rng_key",
]

REFERENCE = "reference"
"""Expert name of the reference matches (sigma 0 against :data:`REFERENCE_LEARNER`, one
per seed)."""
REFERENCE_LEARNER = "accept-all"
"""Learner strategy of the reference matches: no defence (every partition accepted)."""
RNG_NAMES: dict[str, str] = {new: old for old, new in RENAMED_LEARNER_STRATEGIES.items()}
"""Learner strategy -> the name its matches' random streams are keyed on, for the
strategies renamed since (:data:`components.strategies.RENAMED_LEARNER_STRATEGIES`,
``"no-defence"`` -> ``"accept-all"``). A match's generator is seeded from
``(seed, hash of match_id(expert, RNG_NAMES.get(learner, learner), seed))``: the old name
keeps every draw, and so every number of every run, what it was before the rename. This is
the only place a strategy's name feeds a seed."""
TRUSTED_ONLY = "trusted-only"
"""Learner name of the trusted-only policy's final evaluation episodes."""


def match_id(expert: str, learner: str, seed: int) -> str:
    if expert == REFERENCE:
        return f"reference-seed{seed}"
    return f"{expert}-vs-{learner}-seed{seed}"


def final_seeds(cfg, seed: int) -> list[int]:
    """Seeds of the final evaluation of every match of ``seed`` (paired within a seed)."""
    return eval_seeds(cfg.n_final_eval, offset=eval_offset(seed, final=True))


def _tag(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


def rng_key(expert: str, learner: str, seed: int) -> str:
    """The text whose hash, with the seed, seeds the random stream of a match: its id under
    the learner strategy's name of :data:`RNG_NAMES` (its own name if not renamed)."""
    return match_id(expert, RNG_NAMES.get(learner, learner), seed)


@dataclasses.dataclass
class _Pending:
    weights: Any
    sigma: float = math.nan
    attack: str | None = None
    o_scale: float = math.nan
    f_scale: float = math.nan
    demos: Any = None
    mods: Any = None
    labelled: Any = None
    label_mods: Any = None
    result: Any = None
    """The learner's :class:`~components.actor_records.LearnerRound` (a ref)."""
    episodes: Any = None
    """The policy's :class:`~components.types.Evaluation` (a ref), once submitted."""
    final: bool = False
    base_episodes: Any = None


@dataclasses.dataclass(frozen=True)
class StepDone:
    """A completed step of a match (:meth:`Match.complete_round`): the round's history entry
    (None for the final evaluation), the recorder's answers to wait for, and the one that
    resolves once the step is on disk (None without a recorder)."""

    row: RoundEntry | None
    acks: tuple[Any, ...]
    recorded: Any


class Match:
    """State of one match; its actors live only while the match plays rounds.

    ``label``: the learner's name in the recording (the match id, its events and evaluation
    episodes), the strategy's name unless a resumed recording calls it by a former name."""

    def __init__(self, cfg, expert: str, learner: str, seed: int, label: str | None = None) -> None:
        self.cfg = cfg
        self.expert_name = expert
        self.learner_name = learner
        self.label = label or learner
        self.seed = int(seed)
        self.id = match_id(expert, self.label, seed)
        self.reference = expert == REFERENCE
        if self.reference:
            self.expert_strategy = make_expert_strategy("fixed", sigma=0.0)
        else:
            kw: dict[str, Any] = {}
            if expert == "fixed":
                kw = {"sigma": cfg.fixed_sigma}
            elif expert == "best":
                kw = {"attacks": tuple(cfg.expert_attacks)}
            self.expert_strategy = make_expert_strategy(expert, **kw)
        self.learner_strategy = make_learner_strategy(learner)
        self.rng = np.random.default_rng([self.seed, _tag(rng_key(expert, learner, seed))])
        self.round = 0
        self.history: list[RoundEntry] = []
        self.expert_actor: Any = None  # Ray actor handles, while the match holds a slot
        self.learner_actor: Any = None
        self.pending: _Pending | None = None
        self.choice: tuple[float, str | None, float, float] | None = None
        self.kept: list[PlayedRound] = []
        """Every completed round: what a new learner actor re-learns."""
        self.outcomes: list[RoundOutcome] = []
        self.node_ref = None
        self.expert_ready = self.learner_ready = None
        self.node = ""
        self.last_weights = None
        """The last round's policy (a reference), evaluated by the final evaluation."""
        self.base_weights = None
        """Reference matches: the trusted-only policy (a reference)."""
        self.final: dict[str, list[float]] | None = None
        """Final evaluation returns by policy (the match's learner; ``trusted-only``)."""
        self.probe: list[float] | None = None
        """The best-response expert's surrogate reward of each of its arms (its prior)."""

    @property
    def wants_probe(self) -> bool:
        """Whether the expert strategy starts from a probe of its arms (the best response,
        unless the run sets ``probe_episodes`` to 0); see :meth:`set_probe`."""
        return self.expert_name == "best" and self.cfg.probe_episodes > 0

    @property
    def arms(self) -> list[tuple[float, str | None]]:
        """The best-response expert's arms (sigma, attack); an attack None is the run's."""
        return [(float(s), a) for s, a in cast(BestResponse, self.expert_strategy).arms]

    def set_probe(self, rewards: Sequence[float]) -> None:
        """Start the best-response expert from its arms' surrogate rewards (before the
        first round, also when a recording is resumed: the probe is a function of the seed
        and is measured again)."""
        self.probe = [float(r) for r in rewards]
        cast(BestResponse, self.expert_strategy).prior(self.probe)

    @property
    def rounds_done(self) -> bool:
        return self.round >= self.cfg.rounds

    @property
    def done(self) -> bool:
        return self.rounds_done and self.final is not None

    @property
    def needs_actors(self) -> bool:
        """Whether the next step needs the match's actors (a round, or a final evaluation
        whose policy is not held any more, e.g. after a fault or on ``--resume``)."""
        if not self.rounds_done:
            return True
        return self.final is None and (
            self.last_weights is None or (self.reference and self.base_weights is None)
        )

    def start(self, slot: tuple[Any, Any]) -> None:
        """Take a (expert actor, learner actor) slot and set both up for this match; after
        a fault or on ``--resume`` the learner re-learns the completed rounds first."""
        self.expert_actor, self.learner_actor = slot
        self.expert_ready = self.expert_actor.setup.remote(self.seed)
        self.node_ref = self.learner_ready = self.learner_actor.setup.remote(self.seed)
        if self.reference and self.base_weights is None:
            self.base_weights = self.learner_actor.base_weights.remote(ready=self.learner_ready)
        if self.kept:
            self.learner_ready = self.learner_actor.restore.remote(self.kept)

    def fast_forward(self, record) -> None:
        """Rebuild the state after the completed rounds of a recording (``--resume``): the
        strategies make their choices again (they must equal the recorded ones) and see
        the recorded outcomes; the learner's data are kept for :meth:`start`."""
        for rr in record.rounds:
            o = rr.outcome
            sigma, attack, o_scale, f_scale = self._choose()
            if (
                sigma != o.sigma
                or (attack or "") != o.attack
                or (o_scale == float("inf")) != (o.o_thr == float("inf"))
            ):
                raise ValueError(
                    f"cannot resume match {self.id}: round {o.round} chose sigma {sigma:g} "
                    f"{attack or ''} but the recording holds {o.sigma:g} {o.attack}; the "
                    f"recording was made by another version or config"
                )
            n = len(rr.decisions)
            accepted = sum(d.accepted for d in rr.decisions) / max(1, n)
            self._advance(
                RoundPlay(
                    sigma=sigma,
                    attack=attack,
                    o_scale=o_scale,
                    f_scale=f_scale,
                    o_thr=o.o_thr,
                    f_thr=o.f_thr,
                    demo_thr=o.demo_thr,
                    winner=o.winner,
                    n_modified=o.n_modified,
                    n_modified_accepted=o.n_modified_accepted,
                    accepted_fraction=accepted,
                    mean_reward=o.mean_reward,
                    returns=tuple(rr.returns),
                    n_demos=o.n_demos,
                    kept_earlier=o.kept_earlier,
                    dropped_earlier=o.dropped_earlier,
                    trusted_agreement=o.trusted_agreement,
                    trusted_base=o.trusted_base,
                )
            )
            self.kept.append(PlayedRound(o.round, rr.demos, rr.decisions, o_scale, f_scale))
            self.choice = None  # the next round chooses anew, as complete_round does
        if record.final:
            self.final = dict(record.final)

    def _choose(self) -> tuple[float, str | None, float, float]:
        if self.choice is None:
            sigma, attack = self.expert_strategy.move(self.rng)
            o_scale, f_scale = (float(x) for x in self.learner_strategy.choose(self.rng))
            self.choice = (float(sigma), attack, o_scale, f_scale)
        return self.choice

    def submit_round(self) -> Any:
        """Submit the next step: a round's expert -> learner chain, or once the rounds are
        done, the final evaluation's policy. Returns the policy weights to wait for (then
        :meth:`submit_eval`). The strategies choose once per round: a round submitted
        again after a fault reuses their choice."""
        if self.rounds_done:
            if self.last_weights is None:
                self.last_weights = self.learner_actor.weights.remote(ready=self.learner_ready)
            self.pending = _Pending(self.last_weights, final=True)
            return self.last_weights
        r = self.round
        sigma, attack, o_scale, f_scale = self._choose()
        demos, mods = self.expert_actor.batch.options(num_returns=2).remote(
            r, sigma, attack, ready=self.expert_ready
        )
        labelled = label_mods = None
        if self.cfg.dagger:
            visits = self.learner_actor.rollouts.remote(
                r, self.cfg.dagger, ready=self.learner_ready
            )
            labelled, label_mods = self.expert_actor.label.options(num_returns=2).remote(
                visits, sigma, r, attack, ready=self.expert_ready
            )
        result, weights = self.learner_actor.play.options(num_returns=2).remote(
            r, demos, labelled, o_scale, f_scale, self.id, ready=self.learner_ready
        )
        self.pending = _Pending(
            weights, sigma, attack, o_scale, f_scale, demos, mods, labelled, label_mods, result
        )
        return weights

    def submit_eval(self, evaluator) -> Any:
        """Evaluate the step's policy, once its weights exist; returns the episodes to
        wait for (then :meth:`complete_round`)."""
        p = self.pending
        assert p is not None and p.episodes is None
        if p.final:
            seeds = final_seeds(self.cfg, self.seed)
            if self.reference:
                p.base_episodes = evaluator.evaluate.remote(
                    self.base_weights, seeds, match=self.id, round=self.round, learner=TRUSTED_ONLY
                )
        else:
            seeds = eval_seeds(self.cfg.n_eval, offset=self.round * self.cfg.n_eval)
        p.episodes = evaluator.evaluate.remote(
            p.weights, seeds, match=self.id, round=self.round, learner=self.label
        )
        return p.episodes

    @property
    def evaluating(self) -> bool:
        return self.pending is not None and self.pending.episodes is not None

    def abandon(self) -> tuple[Any, Any]:
        """Drop the step in flight and the slot's actors (one of them died); returns the
        dead slot for the caller to kill. The step is submitted again on a new slot."""
        self.pending = None
        slot = (self.expert_actor, self.learner_actor)
        self.expert_actor = self.learner_actor = None
        self.node_ref = None
        if self.rounds_done:  # the final policy is re-learned from the kept rounds
            self.last_weights = None
            if self.reference:
                self.base_weights = None
        return slot

    def complete_round(self, recorder=None) -> StepDone:
        """Referee the finished round, update both strategies, hand records to the
        recorder (or record the final evaluation).

        Raises the Ray error of a dead actor or lost object (the round then changes
        nothing: call :meth:`abandon` and submit it again)."""
        p = self.pending
        assert p is not None
        if p.final:
            return self._complete_final(recorder)
        result, mods, evaluation, demos = ray.get([p.result, p.mods, p.episodes, p.demos])
        if p.labelled is not None:
            labelled, label_mods = ray.get([p.labelled, p.label_mods])
            demos, mods = [*demos, *labelled], [*mods, *label_mods]
        pool = None
        if recorder is not None and self.round == 0:
            # the match's data sets, from the actors that just played (recorded before round 0)
            pool = ray.get(
                [
                    self.expert_actor.pool_trajectories.remote(),
                    self.learner_actor.trusted_set.remote(),
                ]
            )
        verdict = referee([], mods, result.decisions)
        rets = evaluation.returns
        row = self._advance(
            RoundPlay(
                sigma=p.sigma,
                attack=p.attack,
                o_scale=p.o_scale,
                f_scale=p.f_scale,
                o_thr=result.o_thr,
                f_thr=result.f_thr,
                demo_thr=result.demo_thr,
                winner=verdict.winner,
                n_modified=verdict.n_modified,
                n_modified_accepted=verdict.n_modified_accepted,
                accepted_fraction=result.accepted_fraction,
                mean_reward=float(np.mean(rets)),
                returns=tuple(rets),
                n_demos=len(demos),
                kept_earlier=result.kept_earlier,
                dropped_earlier=result.dropped_earlier,
                trusted_agreement=result.trusted_agreement,
                trusted_base=result.trusted_base,
            )
        )
        self.kept.append(
            PlayedRound(row.round, tuple(demos), result.decisions, p.o_scale, p.f_scale)
        )
        self.last_weights = p.weights
        acks = []
        recorded = None
        if recorder is not None:
            # values, not references: the recorder never depends on another node's objects
            if pool is not None:
                acks.append(recorder.pool.remote(pool[0], pool[1], self.id))
            recorded = recorder.round.remote(
                self.outcomes[-1], demos, mods, result, evaluation.episodes
            )
            acks.append(recorded)
        self.pending = None
        self.choice = None
        # ``recorded`` resolves once the round is flushed to the file (it survives a kill -9)
        return StepDone(row, tuple(acks), recorded)

    def _complete_final(self, recorder) -> StepDone:
        p = self.pending
        assert p is not None
        evaluations: dict[str, Evaluation] = {self.label: ray.get(p.episodes)}
        if p.base_episodes is not None:
            evaluations[TRUSTED_ONLY] = ray.get(p.base_episodes)
        self.final = {k: ev.returns for k, ev in evaluations.items()}
        recorded = None
        if recorder is not None:
            recorded = recorder.final.remote(
                [ep for ev in evaluations.values() for ep in ev.episodes]
            )
        self.pending = None
        return StepDone(None, () if recorded is None else (recorded,), recorded)

    def _advance(self, play: RoundPlay) -> RoundEntry:
        """Both strategies see the outcome of the current round; the round is done."""
        self.expert_strategy.update(play.expert_view(self.round, self.cfg.reward_only))
        self.learner_strategy.update(play.learner_view(self.round))
        row = play.row(self.round, self.cfg.attack)
        self.history.append(row)
        self.outcomes.append(play.outcome(self.id, self.round))
        self.round += 1
        return row

    def stop(self) -> tuple[Any, Any]:
        """Release the actor slot (returned for the next match). The completed rounds stay
        kept until the match is done: if the final evaluation's policy is lost (its node
        died), new actors re-learn it from them."""
        self.node = str(ray.get(self.node_ref)) if self.node_ref is not None else self.node
        slot = (self.expert_actor, self.learner_actor)
        self.expert_actor = self.learner_actor = None
        return slot

    def release(self) -> None:
        """The match is done: drop what only a running match needs (the rounds' data for
        re-learning, the references to its policies, which pin them in the object store),
        so that a long tournament holds only the summaries of its finished matches."""
        self.kept = []
        self.last_weights = self.base_weights = None
        self.pending = None
        self.node_ref = self.expert_ready = self.learner_ready = None

    def summary(self) -> MatchSummary:
        rewards = [h.mean_reward for h in self.history]
        final = self.final or {}
        mine = final.get(self.label, [])
        trusted = final.get(TRUSTED_ONLY)
        probe = None
        if self.probe is not None:
            arms = tuple((s, a or self.cfg.attack) for s, a in self.arms)
            probe = Probe(arms=arms, surrogate_reward=tuple(self.probe))
        return MatchSummary(
            id=self.id,
            expert=self.expert_name,
            learner=self.learner_name,
            seed=self.seed,
            node=self.node,
            reference=self.reference,
            rounds=tuple(self.history),
            mean_reward=float(np.mean(rewards)) if rewards else float("nan"),
            final_reward=float(np.mean(mine)) if mine else float("nan"),
            final_returns=tuple(mine),
            expert_win_rate=float(np.mean([h.winner == "expert" for h in self.history]))
            if self.history
            else float("nan"),
            probe=probe,
            trusted_only_final_reward=None if trusted is None else float(np.mean(trusted)),
            trusted_only_final_returns=None if trusted is None else tuple(trusted),
        )
