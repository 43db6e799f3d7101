"""A tournament's results: the leaderboard, the payoff and win-rate matrices, the meta-game's
equilibrium, the references and the learning curves, from the matches' summaries."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from components.evaluation import seed_interval
from components.metagame import exploitability, nash_bootstrap_table, solve_zero_sum
from components.types import bootstrap_ci
from harness.tournament.config import TournamentConfig
from harness.tournament.game_analysis import exploitability_table, move_changes, moves_by_attack
from harness.tournament.match_records import MatchSummary
from harness.tournament.records import (
    Curve,
    LeaderboardRow,
    Nash,
    NashBootstrap,
    References,
    SeedStat,
    TournamentResults,
    VersusStat,
)

__all__ = ["summarize"]


def _per_seed(ms: Sequence[MatchSummary]) -> dict[int, float]:
    """Each seed's mean final reward over the matches ``ms``."""
    by: dict[int, list[float]] = {}
    for m in ms:
        by.setdefault(m.seed, []).append(m.final_reward)
    return {s: float(np.mean(v)) for s, v in by.items()}


class _Cells:
    """The played matches by learner strategy (and expert strategy), and the references'
    final rewards by seed."""

    def __init__(self, matches: Sequence[MatchSummary]) -> None:
        self.played = [m for m in matches if not m.reference]
        self.refs = [m for m in matches if m.reference]
        self.trusted = {
            m.seed: m.trusted_only_final_reward
            for m in self.refs
            if m.trusted_only_final_reward is not None
        }
        self.clean = {m.seed: m.final_reward for m in self.refs}

    def of(self, learner: str, expert: str | None = None) -> list[MatchSummary]:
        return [
            m
            for m in self.played
            if m.learner == learner and (expert is None or m.expert == expert)
        ]

    def minus_trusted(self, by_seed: dict[int, float]) -> SeedStat | None:
        """``by_seed`` minus trusted-only's final reward, paired by seed (None: no seed
        has both)."""
        common = sorted(set(by_seed) & set(self.trusted))
        if not common:
            return None
        return SeedStat.of({s: by_seed[s] - self.trusted[s] for s in common})


def _leaderboard_row(cells: _Cells, learner: str, experts: Sequence[str]) -> LeaderboardRow:
    ms = cells.of(learner)
    vals = np.array([m.mean_reward for m in ms])
    wins = np.array([1 - m.expert_win_rate for m in ms])
    final = _per_seed(ms)
    lo, hi = bootstrap_ci(vals)
    against = {}
    for e in experts:
        fe = _per_seed(cells.of(learner, e))
        st = SeedStat.of(fe)
        against[e] = VersusStat(st.mean, st.ci95, st.per_seed, cells.minus_trusted(fe))
    worst = min(experts, key=lambda e: against[e].mean)
    return LeaderboardRow(
        learner=learner,
        final_reward=SeedStat.of(final),
        mean_reward=float(vals.mean()),
        ci95=(lo, hi),
        learner_win_rate=float(wins.mean()),
        matches=len(vals),
        worst_expert=worst,
        worst_final_reward=against[worst].mean,
        against=against,
        minus_trusted_only=cells.minus_trusted(final),
    )


def summarize(cfg: TournamentConfig, matches: Sequence[MatchSummary]) -> TournamentResults:
    """Leaderboard, win-rate and payoff matrices, the meta-game's Nash equilibrium, the
    references and the learning curves.

    Every interval is over seeds (a seed is one replicate: its own pool, trusted set and
    final-evaluation episodes): per seed, a learner strategy's final reward is averaged
    over its matches against the expert strategies; the interval is a 95% t-interval of
    those seed means, and comparisons with trusted-only are paired by seed.
    """
    es, ls = list(cfg.expert_strategies), list(cfg.learner_strategies)
    cells = _Cells(matches)
    payoff = np.zeros((len(ls), len(es)))
    payoff_rounds = np.zeros((len(ls), len(es)))
    winrate = np.zeros((len(ls), len(es)))
    for i, learner in enumerate(ls):
        for j, e in enumerate(es):
            ms = cells.of(learner, e)
            payoff[i, j] = float(np.mean([m.final_reward for m in ms]))
            payoff_rounds[i, j] = float(np.mean([m.mean_reward for m in ms]))
            winrate[i, j] = float(np.mean([m.expert_win_rate for m in ms]))
    board = [_leaderboard_row(cells, learner, es) for learner in ls]
    board.sort(key=lambda r: -r.final_reward.mean)
    curves = {learner: _curve(cells.of(learner), cfg.rounds) for learner in ls}
    if cells.refs:
        curves["clean (reference)"] = _curve(cells.refs, cfg.rounds)
    nash = solve_zero_sum(payoff)
    # the meta-game per seed (a seed is one replicate), for the bootstrap of its equilibrium
    per_seed = {(lr, e): _per_seed(cells.of(lr, e)) for lr in ls for e in es}
    boot = nash_bootstrap_table(per_seed, ls, es)
    return TournamentResults(
        config=cfg.to_dict(),
        expert_strategies=tuple(es),
        learner_strategies=tuple(ls),
        leaderboard=tuple(board),
        references=References(SeedStat.of(cells.trusted), SeedStat.of(cells.clean)),
        payoff_matrix=tuple(map(tuple, payoff.tolist())),
        round_payoff_matrix=tuple(map(tuple, payoff_rounds.tolist())),
        expert_win_rate_matrix=tuple(map(tuple, winrate.tolist())),
        nash=Nash(
            learner=dict(zip(ls, map(float, nash.row_strategy), strict=True)),
            expert=dict(zip(es, map(float, nash.col_strategy), strict=True)),
            value=float(nash.value),
            exploitability=float(
                np.sum(exploitability(payoff, nash.row_strategy, nash.col_strategy))
            ),
            bootstrap=None if boot is None else NashBootstrap.from_json(boot),
        ),
        curves=curves,
        matches=tuple(matches),
        moves=move_changes(cells.played),
        moves_by_attack={k: tuple(v) for k, v in moves_by_attack(cells.played).items()},
        exploitability=tuple(exploitability_table(payoff, ls, es, float(nash.value), per_seed)),
    )


def _curve(ms: Sequence[MatchSummary], rounds: int) -> Curve:
    """Mean reward per round over seeds (each seed averaged over its matches), with the
    seed-level 95% interval."""
    mean, lo, hi = [], [], []
    for r in range(rounds):
        by: dict[int, list[float]] = {}
        for m in ms:
            if r < len(m.rounds):
                by.setdefault(m.seed, []).append(m.rounds[r].mean_reward)
        v = [float(np.mean(x)) for x in by.values()]
        a, b = seed_interval(v)
        mean.append(float(np.mean(v)) if v else float("nan"))
        lo.append(a)
        hi.append(b)
    return Curve(tuple(mean), tuple(lo), tuple(hi))
