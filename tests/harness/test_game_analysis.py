"""harness.tournament.game_analysis from the round histories it reads: move changes counted over
round-to-round transitions, the best response's rounds grouped by move and attack, and each
learner strategy's exploitability in a meta-game whose value is known."""

import math

import numpy as np
import pytest

from components.metagame import solve_zero_sum
from harness.tournament.game_analysis import exploitability_table, move_changes, moves_by_attack
from harness.tournament.match_records import MatchSummary, RoundEntry


def _round(o, attack="state-noise", sigma=0.81, reward=100.0, modified=10, accepted=0):
    return RoundEntry(
        round=0,
        sigma=sigma,
        attack=attack,
        o_scale=o,
        f_scale=o,
        o_thr=o,
        f_thr=o,
        demo_thr=o,
        winner="expert",
        n_demos=40,
        n_modified=modified,
        n_modified_accepted=accepted,
        accepted_fraction=0.5,
        kept_earlier=0,
        dropped_earlier=0,
        trusted_agreement=None,
        trusted_base=None,
        mean_reward=reward,
        returns=(reward,),
    )


def _match(expert, learner, seed, rounds, reference=False):
    return MatchSummary(
        id=f"{expert}-vs-{learner}-seed{seed}",
        expert=expert,
        learner=learner,
        seed=seed,
        node="",
        reference=reference,
        rounds=tuple(rounds),
        mean_reward=0.0,
        final_reward=0.0,
        final_returns=(),
        expert_win_rate=0.5,
    )


def test_move_changes_counts_transitions_per_strategy_and_expert():
    matches = [
        _match("best", "paper", 0, [_round(1.0), _round(1.0), _round(0.8), _round(1.0)]),
        _match("fixed", "paper", 0, [_round(1.0), _round(1.0)]),
        _match("best", "fixed", 0, [_round(1.0)] * 3),
        _match("reference", "accept-all", 0, [_round(math.inf), _round(1.0)], reference=True),
    ]
    out = move_changes(matches)
    assert set(out) == {"paper", "fixed"}  # references are not a strategy's play
    assert out["paper"]["best"].to_json() == {
        "transitions": 3,
        "changed": 2,
        "moves": [[0.8, 0.8], [1.0, 1.0]],
        "share": pytest.approx(2 / 3),
    }
    assert out["paper"]["*"].transitions == 4 and out["paper"]["*"].changed == 2
    assert out["paper"]["*"].share == 0.5
    assert out["fixed"]["*"].share == 0.0 and out["fixed"]["*"].moves == ((1.0, 1.0),)


def test_moves_by_attack_averages_within_a_seed_before_over_seeds():
    matches = [
        # seed 0: two rounds of (1.0, state-noise) at 100 and 200 -> 150 for the seed
        _match("best", "paper", 0, [_round(1.0, reward=100.0), _round(1.0, reward=200.0)]),
        # seed 1: one such round at 50, one of another attack
        _match(
            "best",
            "paper",
            1,
            [_round(1.0, reward=50.0, accepted=4), _round(0.8, "mimicry", 0.54, 10.0, 6, 5)],
        ),
        _match("fixed", "paper", 0, [_round(1.0, reward=-999.0)]),  # not the best response
    ]
    rows = {(r.o_scale, r.attack): r for r in moves_by_attack(matches)["paper"]}
    assert set(rows) == {(1.0, "state-noise"), (0.8, "mimicry")}
    noise = rows[(1.0, "state-noise")]
    assert noise.rounds == 3 and noise.reward.seeds == 2
    assert noise.reward.mean == pytest.approx((150.0 + 50.0) / 2)
    assert (noise.modified, noise.modified_accepted) == (30, 4)
    mimicry = rows[(0.8, "mimicry")]
    assert mimicry.sigma == 0.54 and mimicry.reward.mean == 10.0
    assert math.isnan(mimicry.reward.ci95[0])  # one seed: no interval


def test_exploitability_is_the_value_minus_the_worst_case():
    # learner rows, expert columns: row "strict" guarantees 2, row "lax" can be pushed to 1,
    # so the learner's maximin (the game's value) is 2, played by "strict" alone
    payoff = np.array([[3.0, 1.0], [2.0, 2.0]])
    value = solve_zero_sum(payoff).value
    assert value == pytest.approx(2.0)
    per_seed = {("lax", "best"): {0: 0.0, 1: 2.0}, ("strict", "best"): {0: 2.0, 1: 2.0}}
    rows = {
        r.learner: r
        for r in exploitability_table(payoff, ["lax", "strict"], ["fixed", "best"], value, per_seed)
    }
    assert rows["lax"].worst_expert == "best" and rows["lax"].worst == 1.0
    assert rows["lax"].exploitability == pytest.approx(1.0)
    assert rows["strict"].exploitability == pytest.approx(0.0)  # an equilibrium strategy
    assert rows["lax"].best_response_minus_value == pytest.approx(-1.0)
    best = rows["lax"].against_best_response
    assert best is not None and best.mean == 1.0
    no_best = exploitability_table(payoff, ["lax", "strict"], ["fixed", "paper"], value, {})
    assert all("against_best_response" not in r.to_json() for r in no_best)
