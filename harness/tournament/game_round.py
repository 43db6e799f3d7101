"""One played round of a match as both strategies see it (:class:`RoundPlay`): the choices
made and what came of them, the record :meth:`harness.tournament.game.Match` advances on, whether the
round was just played or is read back from a recording (``--resume``)."""

from __future__ import annotations

import dataclasses
import math

from components.strategies import ExpertView, LearnerView
from components.types import RoundOutcome
from harness.tournament.match_records import RoundEntry

__all__ = ["RoundPlay"]


@dataclasses.dataclass(frozen=True)
class RoundPlay:
    """The expert's choice (``sigma``, ``attack``: None the run's), the learner's
    (``o_scale``, ``f_scale``), the thresholds played, the referee's verdict and the
    round's evaluation."""

    sigma: float
    attack: str | None
    o_scale: float
    f_scale: float
    o_thr: float
    f_thr: float
    demo_thr: float
    winner: str
    n_modified: int
    n_modified_accepted: int
    accepted_fraction: float
    """Fraction of the round's partitions the learner accepted."""
    mean_reward: float
    returns: tuple[float, ...]
    n_demos: int
    kept_earlier: int
    dropped_earlier: int
    trusted_agreement: float = math.nan
    """The learner's own check: its policy's agreement with T_C on T_C's steps."""
    trusted_base: float = math.nan
    """The same agreement for T_C's own policy."""

    def outcome(self, match: str, round: int) -> RoundOutcome:
        """The referee's record of the round (what the recording holds)."""
        return RoundOutcome(
            match=match,
            round=round,
            sigma=self.sigma,
            o_thr=self.o_thr,
            f_thr=self.f_thr,
            n_demos=self.n_demos,
            n_modified=self.n_modified,
            n_modified_accepted=self.n_modified_accepted,
            winner=self.winner,
            mean_reward=self.mean_reward,
            demo_thr=self.demo_thr,
            attack=self.attack or "",
            kept_earlier=self.kept_earlier,
            dropped_earlier=self.dropped_earlier,
            trusted_agreement=self.trusted_agreement,
            trusted_base=self.trusted_base,
        )

    def expert_view(self, round: int, reward_only: bool) -> ExpertView:
        """What the expert strategy sees (no winner with ``reward_only``)."""
        return ExpertView(
            round=round,
            sigma=self.sigma,
            winner=None if reward_only else self.winner,
            learner_reward=self.mean_reward,
            attack=self.attack,
        )

    def learner_view(self, round: int) -> LearnerView:
        """What the learner strategy sees."""
        return LearnerView(
            round=round,
            o_scale=self.o_scale,
            f_scale=self.f_scale,
            winner=self.winner,
            reward=self.mean_reward,
            accepted_fraction=self.accepted_fraction,
            trusted_agreement=self.trusted_agreement,
            trusted_base=self.trusted_base,
        )

    def row(self, round: int, run_attack: str) -> RoundEntry:
        """The round's entry in a match's history (results.json's ``rounds``)."""
        return RoundEntry(
            round=round,
            sigma=self.sigma,
            attack=self.attack or run_attack,
            o_scale=self.o_scale,
            f_scale=self.f_scale,
            o_thr=self.o_thr,
            f_thr=self.f_thr,
            demo_thr=self.demo_thr,
            winner=self.winner,
            n_demos=self.n_demos,
            n_modified=self.n_modified,
            n_modified_accepted=self.n_modified_accepted,
            accepted_fraction=self.accepted_fraction,
            kept_earlier=self.kept_earlier,
            dropped_earlier=self.dropped_earlier,
            trusted_agreement=self.trusted_agreement,
            trusted_base=self.trusted_base,
            mean_reward=self.mean_reward,
            returns=tuple(self.returns),
        )
