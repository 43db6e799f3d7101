"""A match rebuilt from its recorded rounds (``--resume``) makes the same choices again."""

import math

import pytest

from components.types import RoundOutcome
from harness.tournament.config import TournamentConfig
from harness.tournament.game import Match
from harness.tournament.resume import MatchRecord, RoundRecord


def _outcome(match, r, sigma, winner):
    return RoundOutcome(
        match=match,
        round=r,
        sigma=sigma,
        o_thr=math.inf,
        f_thr=math.inf,
        n_demos=12,
        n_modified=6,
        n_modified_accepted=6,
        winner=winner,
        mean_reward=0.0,
        demo_thr=math.inf,
    )


def test_fast_forward_chooses_anew_every_round():
    """The paper expert raises sigma by 0.1 after each win: round r of the fast-forward must play
    0.5 + 0.1 r (each round's choice, not the first one's, is checked against the record)."""
    cfg = TournamentConfig.fast(
        expert_strategies=("paper",), learner_strategies=("accept-all",), rounds=4
    )
    m = Match(cfg, "paper", "accept-all", 0)
    outs = [_outcome(m.id, r, 0.5 + 0.1 * r, "expert") for r in range(3)]
    m.fast_forward(MatchRecord(m.id, [RoundRecord(o, [], [], [0.0]) for o in outs], ended=False))
    assert m.round == 3 and len(m.kept) == 3
    assert m._choose()[0] == pytest.approx(0.8)


def test_fast_forward_refuses_a_recording_of_other_choices():
    cfg = TournamentConfig.fast(expert_strategies=("paper",), learner_strategies=("accept-all",))
    m = Match(cfg, "paper", "accept-all", 0)
    outs = [_outcome(m.id, 0, 0.5, "expert"), _outcome(m.id, 1, 0.4, "expert")]
    with pytest.raises(ValueError, match=r"round 1 chose sigma 0\.6"):
        m.fast_forward(
            MatchRecord(m.id, [RoundRecord(o, [], [], [0.0]) for o in outs], ended=False)
        )
