"""The README's game table (harness.reproduce.tables_game) from two small tournaments' results: the
worst case is per seed over the expert strategies, paired with trusted-only by seed, and
the exploitability is the merged meta-game's value minus a strategy's worst mean."""

import dataclasses
import math

import pytest

from harness.reproduce.tables_game import game_table
from harness.tournament.game_analysis import MoveChanges
from harness.tournament.records import (
    LeaderboardRow,
    Nash,
    References,
    SeedStat,
    TournamentResults,
    VersusStat,
)

NAN = (math.nan, math.nan)


def _stat(by: dict[int, float]) -> SeedStat:
    """Only the per-seed values matter to the tables; the rest is NaN."""
    return SeedStat(math.nan, NAN, by)


def _row(learner, finals):
    """finals: expert -> {seed: final reward}"""
    return LeaderboardRow(
        learner=learner,
        final_reward=_stat({}),
        mean_reward=math.nan,
        ci95=NAN,
        learner_win_rate=math.nan,
        matches=0,
        worst_expert="",
        worst_final_reward=math.nan,
        against={e: VersusStat(math.nan, NAN, by) for e, by in finals.items()},
    )


def _doc(rows, moves=None, experts=("fixed", "best")):
    return TournamentResults(
        config={},
        expert_strategies=tuple(experts),
        learner_strategies=tuple(r.learner for r in rows),
        leaderboard=tuple(rows),
        references=References(trusted_only=_stat({0: 100.0, 1: 120.0}), clean=_stat({})),
        payoff_matrix=(),
        round_payoff_matrix=(),
        expert_win_rate_matrix=(),
        nash=Nash({}, {}, math.nan, math.nan, None),
        curves={},
        matches=(),
        moves=moves or {},
    )


def _share(share: float) -> MoveChanges:
    return MoveChanges(transitions=4, changed=int(4 * share), moves=(), share=share)


def test_worst_case_pairs_and_exploitability():
    main = _doc(
        [
            _row("paper", {"fixed": {0: 200.0, 1: 220.0}, "best": {0: 150.0, 1: 230.0}}),
            _row("accept-all", {"fixed": {0: -100.0, 1: -50.0}, "best": {0: 0.0, 1: 10.0}}),
        ],
        moves={"paper": {"best": _share(0.25)}},
    )
    extra = _doc(
        [_row("self-check", {"fixed": {0: 210.0, 1: 210.0}, "best": {0: 210.0, 1: 210.0}})]
    )
    lines = game_table(main, extra)
    by = {line.split(" | ")[0].lstrip("| "): line for line in lines if line.startswith("| ")}
    paper = by["paper rule (referee's bit)"].split(" | ")
    # worst per seed: min(200, 150) = 150 and min(220, 230) = 220 -> mean 185
    assert paper[3].startswith("185.0 [")
    # paired with trusted-only: 150 - 100 and 220 - 120 -> +75.0
    assert paper[4].startswith("+75.0 [")
    # the merged meta-game: self-check guarantees 210 (the value); paper's worst mean is 190
    assert paper[5] == "20.0" and paper[6].rstrip(" |") == "25%"
    assert by["self-check (deployable: no referee)"].split(" | ")[5] == "0.0"
    assert "meta-game's value (210.0)" in lines[-1]
    with pytest.raises(ValueError, match="same expert strategies"):
        game_table(main, dataclasses.replace(extra, expert_strategies=("paper",)))


def test_moves_table_bolds_the_best_move_and_pairs_the_default():
    experts = ["fixed:0.81:state-noise", "fixed:0.81:mimicry"]
    doc = _doc(
        [
            _row("fixed:1", {experts[0]: {0: 200.0, 1: 210.0}, experts[1]: {0: 100.0, 1: 120.0}}),
            _row("fixed:0.8", {experts[0]: {0: 190.0, 1: 190.0}, experts[1]: {0: 150.0, 1: 150.0}}),
        ],
        experts=experts,
    )
    from harness.reproduce.tables_game import moves_table

    lines = moves_table(doc)
    assert lines[0].startswith("| attack (sigma 0.81) | scale 0.8 | scale 1 |")
    noise = next(line for line in lines if line.startswith("| `state-noise`"))
    cells = noise.split(" | ")
    assert cells[2].startswith("**205.0") and not cells[1].startswith("**")
    # scale 1 minus the best other move (0.8), paired: +10 and +20 -> +15
    assert cells[3].startswith("+15.0 [") and "(vs 0.8)" in cells[3]
    mimicry = next(line for line in lines if line.startswith("| `mimicry`")).split(" | ")
    assert mimicry[1].startswith("**150.0") and mimicry[3].startswith("-40.0 [")
