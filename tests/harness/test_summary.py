"""The tournament's summary: seed-level intervals, worst cases, references, curves."""

import math

import numpy as np
import pytest

from components.evaluation import seed_interval
from harness.tournament.config import TournamentConfig
from harness.tournament.match_records import MatchSummary, RoundEntry
from harness.tournament.results import summarize


def test_seed_interval_is_the_t_interval():
    lo, hi = seed_interval([1.0, 2.0, 3.0])
    half = 4.302652729911275 / math.sqrt(3)  # t(0.975, 2 dof) x sd 1 / sqrt(3)
    assert lo == pytest.approx(2 - half) and hi == pytest.approx(2 + half)
    assert all(math.isnan(x) for x in seed_interval([5.0]))


def _round(k, reward):
    return RoundEntry(
        round=k,
        sigma=0.5,
        attack="reward-gradient",
        o_scale=1.0,
        f_scale=1.0,
        o_thr=1.0,
        f_thr=1.0,
        demo_thr=1.0,
        winner="expert",
        n_demos=8,
        n_modified=4,
        n_modified_accepted=1,
        accepted_fraction=0.5,
        kept_earlier=0,
        dropped_earlier=0,
        trusted_agreement=None,
        trusted_base=None,
        mean_reward=reward,
        returns=(reward,),
    )


def _match(expert, learner, seed, final, rounds=(0.0, 0.0), reference=False, trusted=None):
    return MatchSummary(
        id=f"{expert}-{learner}-{seed}",
        expert=expert,
        learner=learner,
        seed=seed,
        node="",
        reference=reference,
        rounds=tuple(_round(k, r) for k, r in enumerate(rounds)),
        mean_reward=float(np.mean(rounds)),
        final_reward=final,
        final_returns=(final,),
        expert_win_rate=0.5,
        trusted_only_final_reward=trusted,
        trusted_only_final_returns=None if trusted is None else (trusted,),
    )


def test_summary_worst_case_references_and_paired_differences():
    cfg = TournamentConfig.fast(
        expert_strategies=("fixed", "paper"),
        learner_strategies=("accept-all", "paper"),
        seeds=(0, 1, 2),
    )
    finals = {
        ("fixed", "accept-all"): -100.0,
        ("paper", "accept-all"): 50.0,
        ("fixed", "paper"): 210.0,
        ("paper", "paper"): 190.0,
    }
    matches = [
        _match(e, lr, s, v + 10 * s, rounds=(v - 20, v))
        for (e, lr), v in finals.items()
        for s in (0, 1, 2)
    ]
    matches += [
        _match("reference", "accept-all", s, 240.0 + s, reference=True, trusted=170.0 + s)
        for s in (0, 1, 2)
    ]
    res = summarize(cfg, matches)
    board = {r.learner: r for r in res.leaderboard}
    assert [r.learner for r in res.leaderboard] == ["paper", "accept-all"]
    paper = board["paper"]
    assert paper.final_reward.mean == pytest.approx(200.0 + 10.0)
    assert paper.worst_expert == "paper" and paper.worst_final_reward == pytest.approx(200.0)
    assert board["accept-all"].worst_expert == "fixed"
    # paired by seed: (190 + 10 s) - (170 + s) -> 20 + 9 s
    d = paper.against["paper"].minus_trusted_only
    assert d is not None and d.to_json()["per_seed"] == {"0": 20.0, "1": 29.0, "2": 38.0}
    assert res.references.trusted_only.mean == pytest.approx(171.0)
    assert res.references.clean.mean == pytest.approx(241.0)
    # the reference matches stay out of the payoff matrix; rows: learners, columns: experts
    assert res.to_json()["payoff_matrix"] == [[-90.0, 60.0], [220.0, 200.0]]
    # per round: the mean over seeds of each seed's mean over the two experts (rounds v - 20, v)
    assert list(res.curves["paper"].mean) == pytest.approx([180.0, 200.0])
    assert set(res.curves) == {"accept-all", "paper", "clean (reference)"}
    # the equilibrium (paper rule vs the paper expert) holds for every seed: the bootstrap
    # over seeds never moves its support
    boot = res.nash.bootstrap
    assert boot is not None
    assert list(boot.seeds) == [0, 1, 2] and boot.support_stable == 1.0
    assert boot.learner_in_support == {"accept-all": 0.0, "paper": 1.0}
    assert boot.expert_in_support == {"fixed": 0.0, "paper": 1.0}
    lo, hi = boot.value_ci95
    assert 190.0 <= lo <= hi <= 210.0  # the per-seed values 190, 200, 210


def test_summary_of_one_seed_has_no_bootstrap():
    cfg = TournamentConfig.fast(expert_strategies=("fixed",), learner_strategies=("paper",))
    res = summarize(cfg, [_match("fixed", "paper", 0, 100.0)])
    assert res.nash.bootstrap is None
