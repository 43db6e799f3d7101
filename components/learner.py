"""The defended learner: Algorithm 1 over the rounds of a game, its policies and its memory.

The filter (partitions, distances, decision) is :mod:`components.scoring`; the policy the
learner returns is a :class:`~components.chained_policy.ChainedPolicy`.

Per-partition policies
    Pi_i is first learned by behaviour cloning from T_C,i, then updated (warm start) on
    T_C,i plus the accepted partitions i, each accepted step weighted by its beta.

Across the rounds of a game (:meth:`DefendedLearner.play`)
    ``memory = "aggregate"`` keeps every partition accepted in any round; ``"redecide"``
    keeps every demonstration with its scores, decides all of them again under each
    round's thresholds and refits the policies whose accepted data changed (see
    :meth:`DefendedLearner.play`). DAgger rollouts of the current policy
    (:meth:`DefendedLearner.rollouts`), labelled by the expert, are decided like any
    demonstration.

The learner receives demonstrations only (plain :class:`Trajectory` records); it never
receives :class:`Modification` records. Only :func:`components.referee.oracle_decisions`
(the sweep's ``oracle`` reference line, decided by the referee) reads the ground truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from components.actor_records import RoundData, RoundStats
from components.chained_policy import ChainedPolicy
from components.evaluation import NARROW_SEEDS, WIDE_DAGGER_BASE
from components.learner_config import LearnerConfig
from components.policies import MLPPolicy
from components.scoring import (
    PartitionScorer,
    check_threshold,
    decide_demonstration,
    unscored_decisions,
)
from components.training import PartData, train_bc, train_bc_many, train_bc_stacked
from components.transitions import TransitionCheck
from components.types import PartitionDecision, Trajectory, partition_bounds

__all__ = ["DAGGER_SEED_BASE", "DefendedLearner"]


DAGGER_SEED_BASE = 5_000_000
"""Reset seeds of the learner's DAgger rollouts start here: above every training seed of a
demonstration pool or trusted set, below the evaluation seeds."""


class DefendedLearner:
    """Algorithm 1 over one or many rounds: filter, update the Pi_i, chain them.

    Across rounds the learner either keeps every partition it ever accepted (``memory =
    "aggregate"``: the DAgger data set grows round after round) or decides every
    demonstration it holds again each round (``"redecide"``, :meth:`play`).
    """

    def __init__(
        self, trusted: Sequence[Trajectory], cfg: LearnerConfig | None = None, *, seed: int = 0
    ) -> None:
        self.cfg = cfg or LearnerConfig()
        self.seed = int(seed)
        self.scorer = PartitionScorer(trusted, self.cfg)
        self.transitions = TransitionCheck.fit(trusted) if self.cfg.transitions else None
        n = self.cfg.n_partitions
        self.data = [PartData([], [], []) for _ in range(n)]
        self.sel_obs: list[np.ndarray] = []
        self.sel_y: list[np.ndarray] = []
        sel_obs, sel_y = self.sel_obs, self.sel_y
        for t in trusted:
            b = partition_bounds(len(t), n)
            for i in range(n):
                d = self.data[i]
                d.obs.append(np.asarray(t.obs[b[i] : b[i + 1]]))
                d.acts.append(np.asarray(t.acts[b[i] : b[i + 1]]))
                d.w.append(np.ones(b[i + 1] - b[i], np.float32))
                sel_obs.append(np.asarray(t.obs[b[i] : b[i + 1]]))
                sel_y.append(np.full(b[i + 1] - b[i], i))
        self.trusted_data = [d.copy() for d in self.data]
        self.trusted_sel = (list(sel_obs), list(sel_y))
        self.selector = self._train_selector()
        self._pooled: MLPPolicy | None = None
        self.base = self._train(list(range(n)), [None] * n)
        self.base_selector = self.selector
        self.policies = list(self.base)
        self._thresholds: tuple[float, float] | None = None
        self.store: list[tuple[Trajectory, np.ndarray, np.ndarray]] = []
        """``redecide``: every demonstration received, with its (o, f) rows."""
        self.current: dict[tuple[int, int], float] = {}
        """``redecide``: (store index, partition) -> beta of what is accepted now."""

    def _train_selector(
        self, init: MLPPolicy | None = None, updates: int = 0, round: int = 0
    ) -> MLPPolicy:
        """The selector from scratch, or (``updates`` > 0) continued from ``init`` for about
        that many steps (at least one pass over the data)."""
        epochs, min_updates = (1, updates) if updates else (self.cfg.epochs, self.cfg.min_updates)
        return train_bc(
            np.concatenate(self.sel_obs),
            np.concatenate(self.sel_y),
            seed=self.seed + 7_919 * int(round) * bool(updates),
            epochs=epochs,
            n_classes=self.cfg.n_partitions,
            hidden=self.cfg.hidden,
            init=init,
            name="selector",
            min_updates=min_updates,
        )

    def _train(self, parts: Sequence[int], inits: Sequence[MLPPolicy | None]) -> list[MLPPolicy]:
        """Full fits of the Pi_i of ``parts``, each from its init on its data, computed
        together as one stacked model (:func:`train_bc_many`: each equal to its own
        ``train_bc`` fit up to rounding; the budget-bound refits of :meth:`play` use
        :func:`train_bc_stacked`). ``partition_init = "pooled"``: each starts instead from
        :meth:`pooled_policy`, fitted first."""
        if parts and self.cfg.partition_init == "pooled":
            inits = [self.pooled_policy()] * len(parts)
        return train_bc_many(
            [self.data[i].arrays() for i in parts],
            list(inits),
            seeds=[self.seed * 101 + i for i in parts],
            epochs=self.cfg.epochs,
            hidden=self.cfg.hidden,
            names=[f"pi_{i}" for i in parts],
            min_updates=self.cfg.min_updates,
        )

    def pooled_policy(self) -> MLPPolicy:
        """One policy fitted on T_C's trajectories whole (every partition's trusted data),
        with the full schedule and a seed of its own; fitted once, as T_C never changes.
        Only trusted data goes into it, so a demonstration the filter lets in by mistake
        stays in its own partition's policy."""
        if self._pooled is None:
            every = [d.arrays() for d in self.trusted_data]
            obs, acts, w = (np.concatenate([a[k] for a in every]) for k in range(3))
            self._pooled = train_bc(
                obs,
                acts,
                w,
                seed=self.seed * 101 + self.cfg.n_partitions,
                epochs=self.cfg.epochs,
                hidden=self.cfg.hidden,
                name="pooled",
                min_updates=self.cfg.min_updates,
            )
        return self._pooled

    @property
    def policy(self) -> ChainedPolicy:
        return ChainedPolicy(self.selector, self.policies)

    def default_thresholds(self) -> tuple[float, float]:
        if self._thresholds is None:
            self._thresholds = self.scorer.clean_thresholds()
        return self._thresholds

    def default_demo_threshold(self) -> float:
        """The demonstration-level threshold from T_C (inf when ``demo_quantile`` is None)."""
        return self.scorer.clean_demo_threshold()

    def filter(
        self,
        demos: Sequence[Trajectory],
        o_thr: float | None = None,
        f_thr: float | None = None,
        *,
        demo_thr: float | None = None,
        round: int = 0,
        match: str = "",
    ) -> list[PartitionDecision]:
        """Score and decide every partition of every demonstration.

        ``demo_thr``: the demonstration-level threshold; by default T_C's under the default
        thresholds and none (inf) when ``o_thr`` / ``f_thr`` are given."""
        # explicit thresholds alone: Algorithm 1's per-partition rule, no demonstration-level check
        checked = (o_thr is None and f_thr is None) or demo_thr is not None
        o_thr, f_thr, demo_thr = self._thresholds_of(o_thr, f_thr, demo_thr)
        o, f = self.scorer.score(demos)
        return self._decide(
            demos, o, f, o_thr, f_thr, demo_thr, round=round, match=match, checked=checked
        )

    def _thresholds_of(
        self, o_thr: float | None, f_thr: float | None, demo_thr: float | None
    ) -> tuple[float, float, float]:
        defaults = o_thr is None and f_thr is None
        d_o, d_f = self.default_thresholds() if (o_thr is None or f_thr is None) else (o_thr, f_thr)
        o_thr = check_threshold("o_thr", d_o if o_thr is None else o_thr)
        f_thr = check_threshold("f_thr", d_f if f_thr is None else f_thr)
        if demo_thr is None:
            demo_thr = self.default_demo_threshold() if defaults else math.inf
        return o_thr, f_thr, check_threshold("demo_thr", demo_thr)

    def _decide(
        self,
        demos: Sequence[Trajectory],
        o: np.ndarray,
        f: np.ndarray,
        o_thr: float,
        f_thr: float,
        demo_thr: float,
        *,
        round: int,
        match: str,
        checked: bool = True,
    ) -> list[PartitionDecision]:
        """Decisions from the scores; ``checked``: with the demonstration-level check's
        count of rejected partitions (``demo_max_rejected``) as well as ``demo_thr``."""
        out = []
        max_rejected = self.cfg.demo_max_rejected if checked else None
        for d, t in enumerate(demos):
            b = partition_bounds(len(t), self.cfg.n_partitions)
            rule = decide_demonstration(
                o[d],
                f[d],
                o_thr,
                f_thr,
                demo_thr,
                self.cfg.beta_hi,
                self.cfg.beta_mid,
                max_rejected=max_rejected,
            )
            for i, (verdict, beta) in enumerate(rule):
                out.append(
                    PartitionDecision(
                        round=round,
                        traj_id=t.id,
                        partition=i,
                        start=b[i],
                        stop=b[i + 1],
                        occupancy=o[d, i],
                        frechet=f[d, i],
                        o_thr=o_thr,
                        f_thr=f_thr,
                        verdict=verdict,
                        beta=beta,
                        match=match,
                    )
                )
        if self.transitions is not None and checked and math.isfinite(o_thr):
            return self.transitions.apply(demos, out)
        return out

    def clone(self) -> DefendedLearner:
        """An independent copy (data lists and policies copied; the read-only scorer,
        arrays and networks shared: updates never modify them in place)."""
        twin = object.__new__(DefendedLearner)
        twin.__dict__.update(self.__dict__)
        twin.data = [d.copy() for d in self.data]
        twin.sel_obs, twin.sel_y = list(self.sel_obs), list(self.sel_y)
        twin.policies = list(self.policies)
        twin.base = list(self.base)
        twin.store = list(self.store)
        twin.current = dict(self.current)
        return twin

    def unscored(
        self, demos: Sequence[Trajectory], *, round: int = 0, match: str = ""
    ) -> list[PartitionDecision]:
        """One ACCEPT_HI decision per partition without scoring it (o and f NaN, thresholds
        inf): for a caller that decides by other means (the sweep's oracle)."""
        return unscored_decisions(demos, self.cfg, round=round, match=match)

    def update(
        self, demos: Sequence[Trajectory], decisions: Sequence[PartitionDecision]
    ) -> ChainedPolicy:
        """Add the accepted partitions (weighted by beta) and retrain the Pi_i they touch."""
        return self._retrain(self._add(demos, decisions))

    def restore(
        self,
        rounds: Sequence[tuple[Sequence[Trajectory], Sequence[PartitionDecision]]]
        | Sequence[RoundData],
    ) -> ChainedPolicy:
        """Rebuild the state after the given rounds, in order, on a fresh learner.

        ``aggregate``: each round's (demonstrations, decisions); every touched Pi_i and the
        selector are trained once (every fit is seeded and starts from the same point,
        ``base[i]`` or a fresh selector, on the whole data set, so the result equals the
        state reached round by round). ``redecide``: each round's :class:`RoundData`,
        played again in order (:meth:`play`), which reproduces every fit."""
        if self.cfg.memory == "redecide":
            policy = self.policy
            for rd in rounds:
                if not isinstance(rd, RoundData):
                    raise TypeError("a redecide learner restores from RoundData records")
                policy, _, _ = self.play(rd.demos, rd.o_thr, rd.f_thr, rd.demo_thr, round=rd.round)
            return policy
        touched: set[int] = set()
        for rd in rounds:
            if isinstance(rd, RoundData):
                raise TypeError(
                    "an aggregate learner restores from (demonstrations, decisions) pairs"
                )
            demos, decisions = rd
            touched |= self._add(demos, decisions)
        return self._retrain(touched)

    def _add(self, demos: Sequence[Trajectory], decisions: Sequence[PartitionDecision]) -> set[int]:
        by_id = {t.id: t for t in demos}
        touched = set()
        for dec in decisions:
            if not dec.accepted or dec.beta <= 0:
                continue
            t = by_id[dec.traj_id]
            d = self.data[dec.partition]
            d.obs.append(np.asarray(t.obs[dec.start : dec.stop]))
            d.acts.append(np.asarray(t.acts[dec.start : dec.stop]))
            d.w.append(np.full(dec.stop - dec.start, dec.beta, np.float32))
            self.sel_obs.append(np.asarray(t.obs[dec.start : dec.stop]))
            self.sel_y.append(np.full(dec.stop - dec.start, dec.partition))
            touched.add(dec.partition)
        return touched

    def _retrain(self, touched: set[int]) -> ChainedPolicy:
        parts = sorted(touched)
        for i, pol in zip(parts, self._train(parts, [self.base[i] for i in parts]), strict=True):
            self.policies[i] = pol
        if touched:
            # the initiation sets follow the accepted data too: more states covered
            self.selector = self._train_selector()
        return self.policy

    def fit(
        self,
        demos: Sequence[Trajectory],
        o_thr: float | None = None,
        f_thr: float | None = None,
        *,
        demo_thr: float | None = None,
        round: int = 0,
        match: str = "",
    ) -> tuple[ChainedPolicy, list[PartitionDecision]]:
        decisions = self.filter(demos, o_thr, f_thr, demo_thr=demo_thr, round=round, match=match)
        return self.update(demos, decisions), decisions

    # -- the game: one round
    def play(
        self,
        demos: Sequence[Trajectory],
        o_thr: float,
        f_thr: float,
        demo_thr: float,
        *,
        round: int = 0,
        match: str = "",
    ) -> tuple[ChainedPolicy, list[PartitionDecision], RoundStats]:
        """One round of the game under the thresholds ``(o_thr, f_thr, demo_thr)``.

        Returns the policy, the decisions on this round's demonstrations and what happened
        to the earlier ones. ``aggregate``: Algorithm 1 on the new demonstrations, whose
        accepted partitions join the data for good (:meth:`fit`). ``redecide``: the new
        demonstrations join every earlier one with their scores; all are decided again
        under this round's thresholds and the data set becomes T_C plus what is accepted
        now. Each Pi_i (and the selector) whose accepted data is unchanged is kept; one
        whose data only grew continues from its current weights for ``warm_updates``
        steps; one that lost data is refitted from its trusted base (T_C's policy) for as
        many steps, seeded by the partition alone, so that it is a function of the
        current data and a partition a stricter round rejects leaves no trace; one with
        nothing accepted is T_C's policy itself. ``warm_updates`` = 0: every refit is a
        full fit from the trusted base.
        """
        o_thr, f_thr, demo_thr = self._thresholds_of(o_thr, f_thr, demo_thr)
        n = self.cfg.n_partitions
        o, f = self.scorer.score(demos) if demos else (np.zeros((0, n)),) * 2
        if self.cfg.memory == "aggregate":
            decisions = self._decide(demos, o, f, o_thr, f_thr, demo_thr, round=round, match=match)
            return self.update(demos, decisions), decisions, RoundStats(0, 0, 0)
        n_before = len(self.store)
        self.store.extend(zip(demos, o, f, strict=True))
        # every demonstration held, decided under this round's thresholds (the new ones last)
        every = self._decide(
            [t for t, _, _ in self.store],
            np.array([r for _, r, _ in self.store]).reshape(-1, n),
            np.array([r for _, _, r in self.store]).reshape(-1, n),
            o_thr,
            f_thr,
            demo_thr,
            round=round,
            match=match,
        )
        decisions = every[n_before * n :]
        accepted = {
            (k // n, d.partition): d.beta for k, d in enumerate(every) if d.accepted and d.beta > 0
        }
        earlier = {key: b for key, b in accepted.items() if key[0] < n_before}
        kept = sum(1 for key, b in earlier.items() if self.current.get(key) == b)
        dropped = sum(1 for key, b in self.current.items() if accepted.get(key) != b)
        regained = len(earlier) - kept
        self._rebuild(accepted, round)
        return self.policy, decisions, RoundStats(kept, dropped, regained)

    def _rebuild(self, accepted: dict[tuple[int, int], float], round: int) -> None:
        """Make T_C plus ``accepted`` the data set and refit what it changed (see :meth:`play`)."""
        n = self.cfg.n_partitions
        old = self.current
        self.data = [d.copy() for d in self.trusted_data]
        self.sel_obs, self.sel_y = list(self.trusted_sel[0]), list(self.trusted_sel[1])
        for (k, i), beta in sorted(accepted.items()):
            t = self.store[k][0]
            b = partition_bounds(len(t), n)
            obs = np.asarray(t.obs[b[i] : b[i + 1]])
            d = self.data[i]
            d.obs.append(obs)
            d.acts.append(np.asarray(t.acts[b[i] : b[i + 1]]))
            d.w.append(np.full(len(obs), beta, np.float32))
            self.sel_obs.append(obs)
            self.sel_y.append(np.full(len(obs), i))
        self.current = dict(accepted)
        warm = int(self.cfg.warm_updates)
        changed_any = lost_any = False
        fits: list[
            tuple[int, MLPPolicy, int]
        ] = []  # (partition, start, seed) of the warm-budget fits
        full: list[int] = []  # the partitions refitted in full (warm == 0)
        for i in range(n):
            was = {key: b for key, b in old.items() if key[1] == i}
            now = {key: b for key, b in accepted.items() if key[1] == i}
            if was == now:
                continue
            changed_any = True
            lost = any(now.get(key) != b for key, b in was.items())
            lost_any |= lost
            if not now:  # nothing of partition i accepted any more: T_C's policy itself
                self.policies[i] = self.base[i]
            elif warm == 0:  # a full fit from T_C's policy
                full.append(i)
            elif lost:  # from T_C's policy, seeded by the partition: a function of the data alone
                fits.append((i, self.base[i], self.seed * 101 + i))
            else:  # the data only grew: continue
                fits.append((i, self.policies[i], self.seed * 101 + i + 7_919 * int(round)))
        for i, pol in zip(full, self._train(full, [self.base[i] for i in full]), strict=True):
            self.policies[i] = pol
        if fits:  # the Pi_i to refit train together, as one stacked model
            fitted = train_bc_stacked(
                [self.data[i].arrays() for i, _, _ in fits],
                [init for _, init, _ in fits],
                seeds=[seed for _, _, seed in fits],
                updates=warm,
                names=[f"pi_{i}" for i, _, _ in fits],
            )
            for (i, _, _), pol in zip(fits, fitted, strict=True):
                self.policies[i] = pol
        if changed_any:
            if not accepted:
                self.selector = self.base_selector
            elif warm == 0:
                self.selector = self._train_selector()
            elif lost_any:
                self.selector = self._train_selector(init=self.base_selector, updates=warm, round=0)
            else:
                self.selector = self._train_selector(init=self.selector, updates=warm, round=round)

    def dagger_seeds(self, round: int, n: int) -> list[int]:
        """Reset seeds of the learner's own rollouts in ``round`` (disjoint from every
        demonstration and evaluation seed)."""
        base = DAGGER_SEED_BASE if self.seed < NARROW_SEEDS else WIDE_DAGGER_BASE
        return [base + self.seed * 100_000 + int(round) * 1_000 + k for k in range(n)]

    def rollouts(self, round: int, n: int, *, id_base: int = 2_000_000) -> list[Trajectory]:
        """DAgger's first half: ``n`` episodes of the current policy, to be labelled by the
        expert (whose labels pass the same filter as any demonstration)."""
        return self._visits(
            self.dagger_seeds(round, n), [id_base + int(round) * 1_000 + k for k in range(n)]
        )

    def _visits(self, seeds: Sequence[int], ids: Sequence[int]) -> list[Trajectory]:
        """Episodes of the current policy long enough to cut into N partitions."""
        from components.env import rollout

        visits = rollout(self.policy, seeds, source="dagger", ids=ids)
        return [t for t in visits if len(t) >= self.cfg.n_partitions]

    def dagger(
        self,
        label: Callable[[np.ndarray], np.ndarray],
        seeds: Sequence[int],
        o_thr: float | None = None,
        f_thr: float | None = None,
        *,
        round: int = 0,
        match: str = "",
        id_base: int = 1_000_000,
    ) -> tuple[ChainedPolicy, list[PartitionDecision], list[Trajectory]]:
        """One DAgger iteration: roll out the current policy on ``seeds``, have the expert
        (``label``, which may lie) label every visited state, and pass the labelled
        rollouts through the same accept/reject filter before the update."""
        visits = self._visits(seeds, [id_base + k for k in range(len(seeds))])
        labelled = [t.replace(acts=np.asarray(label(t.obs[:-1]), np.int64)) for t in visits]
        policy, decisions = self.fit(labelled, o_thr, f_thr, round=round, match=match)
        return policy, decisions, labelled
