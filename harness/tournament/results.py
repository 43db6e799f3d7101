"""A tournament's results: the leaderboard, the payoff and win-rate matrices, the meta-game's
equilibrium, the references and the learning curves, from the matches' summaries."""

from __future__ import annotations

from typing import Any

import numpy as np

from components.evaluation import seed_interval
from components.metagame import exploitability, nash_bootstrap_table, solve_zero_sum
from components.types import bootstrap_ci
from harness.tournament.config import TournamentConfig
from harness.tournament.game_analysis import exploitability_table, move_changes, moves_by_attack

__all__ = ["summarize"]


def _seed_stat(values: dict[int, float]) -> dict[str, Any]:
    seeds = sorted(values)
    v = [values[s] for s in seeds]
    return {
        "mean": float(np.mean(v)) if v else float("nan"),
        "ci95": list(seed_interval(v)),
        "per_seed": {str(s): float(values[s]) for s in seeds},
    }


def summarize(cfg: TournamentConfig, matches: list[dict[str, Any]]) -> dict[str, Any]:
    """Leaderboard, win-rate and payoff matrices, the meta-game's Nash equilibrium, the
    references and the learning curves.

    Every interval is over seeds (a seed is one replicate: its own pool, trusted set and
    final-evaluation episodes): per seed, a learner strategy's final reward is averaged
    over its matches against the expert strategies; the interval is a 95% t-interval of
    those seed means, and comparisons with trusted-only are paired by seed.
    """
    es, ls = list(cfg.expert_strategies), list(cfg.learner_strategies)
    played = [m for m in matches if not m.get("reference")]
    refs = [m for m in matches if m.get("reference")]
    trusted = {
        m["seed"]: m["trusted_only_final_reward"] for m in refs if "trusted_only_final_reward" in m
    }
    clean = {m["seed"]: m["final_reward"] for m in refs}

    def cell(learner: str, expert: str | None) -> list[dict[str, Any]]:
        return [
            m
            for m in played
            if m["learner"] == learner and (expert is None or m["expert"] == expert)
        ]

    def per_seed(ms: list[dict[str, Any]], key: str) -> dict[int, float]:
        by: dict[int, list[float]] = {}
        for m in ms:
            by.setdefault(m["seed"], []).append(m[key])
        return {s: float(np.mean(v)) for s, v in by.items()}

    payoff = np.zeros((len(ls), len(es)))
    payoff_rounds = np.zeros((len(ls), len(es)))
    winrate = np.zeros((len(ls), len(es)))
    for i, learner in enumerate(ls):
        for j, e in enumerate(es):
            ms = cell(learner, e)
            payoff[i, j] = float(np.mean([m["final_reward"] for m in ms]))
            payoff_rounds[i, j] = float(np.mean([m["mean_reward"] for m in ms]))
            winrate[i, j] = float(np.mean([m["expert_win_rate"] for m in ms]))
    board = []
    for learner in ls:
        ms = cell(learner, None)
        vals = np.array([m["mean_reward"] for m in ms])
        wins = np.array([1 - m["expert_win_rate"] for m in ms])
        final = per_seed(ms, "final_reward")
        against = {}
        for e in es:
            fe = per_seed(cell(learner, e), "final_reward")
            row = _seed_stat(fe)
            common = sorted(set(fe) & set(trusted))
            if common:
                row["minus_trusted_only"] = _seed_stat({s: fe[s] - trusted[s] for s in common})
            against[e] = row
        worst = min(es, key=lambda e: against[e]["mean"])
        entry = {
            "learner": learner,
            "final_reward": _seed_stat(final),
            "mean_reward": float(vals.mean()),
            "ci95": list(bootstrap_ci(vals)),
            "learner_win_rate": float(wins.mean()),
            "matches": len(vals),
            "worst_expert": worst,
            "worst_final_reward": against[worst]["mean"],
            "against": against,
        }
        common = sorted(set(final) & set(trusted))
        if common:
            entry["minus_trusted_only"] = _seed_stat({s: final[s] - trusted[s] for s in common})
        board.append(entry)
    board.sort(key=lambda r: -r["final_reward"]["mean"])
    curves = {}
    for learner in ls:
        ms = cell(learner, None)
        curves[learner] = _curve(ms, cfg.rounds)
    if refs:
        curves["clean (reference)"] = _curve(refs, cfg.rounds)
    nash = solve_zero_sum(payoff)
    # the meta-game per seed (a seed is one replicate), for the bootstrap of its equilibrium
    cells = {(lr, e): per_seed(cell(lr, e), "final_reward") for lr in ls for e in es}
    boot = nash_bootstrap_table(cells, ls, es)
    return {
        "config": cfg.to_dict(),
        "expert_strategies": es,
        "learner_strategies": ls,
        "leaderboard": board,
        "references": {"trusted_only": _seed_stat(trusted), "clean": _seed_stat(clean)},
        "payoff_matrix": payoff.tolist(),
        "payoff": "final reward (mean over seeds) of each learner strategy (rows) against each "
        "expert strategy (columns)",
        "round_payoff_matrix": payoff_rounds.tolist(),
        "expert_win_rate_matrix": winrate.tolist(),
        "nash": {
            "learner": dict(zip(ls, map(float, nash.row_strategy), strict=True)),
            "expert": dict(zip(es, map(float, nash.col_strategy), strict=True)),
            "value": float(nash.value),
            "exploitability": float(
                np.sum(exploitability(payoff, nash.row_strategy, nash.col_strategy))
            ),
            "bootstrap": boot,
        },
        "curves": curves,
        "moves": move_changes(played),
        "moves_by_attack": moves_by_attack(played),
        "exploitability": exploitability_table(payoff, ls, es, float(nash.value), cells),
        "matches": matches,
    }


def _curve(ms: list[dict[str, Any]], rounds: int) -> dict[str, Any]:
    """Mean reward per round over seeds (each seed averaged over its matches), with the
    seed-level 95% interval."""
    mean, lo, hi = [], [], []
    for r in range(rounds):
        by: dict[int, list[float]] = {}
        for m in ms:
            if r < len(m["rounds"]):
                by.setdefault(m["seed"], []).append(m["rounds"][r]["mean_reward"])
        v = [float(np.mean(x)) for x in by.values()]
        a, b = seed_interval(v)
        mean.append(float(np.mean(v)) if v else float("nan"))
        lo.append(a)
        hi.append(b)
    return {"mean": mean, "lo": lo, "hi": hi}
