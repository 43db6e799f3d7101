"""The README's table of the default tournament (``results/tournament-every-attack``, the
robust learner against a best response over every attack) with the deployable learner
(``results/tournament-self-check``, the same seeds and experts): each learner strategy's final
reward against each expert strategy, its worst case over them, paired with trusted-only,
its exploitability in the meta-game of both runs together, and how often it changed its
move against the best response. Registered in :data:`harness.reproduce.tables.TABLES`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from components.evaluation import seed_interval
from components.metagame import solve_zero_sum
from harness.reporting.formatting import fmt
from harness.reproduce.markdown import Docs
from harness.reproduce.tables_tournament import results_of
from harness.tournament.records import LeaderboardRow, TournamentResults

__all__ = ["GAME", "MOVES", "SELF_CHECK", "game", "game_table", "moves", "moves_table"]

GAME = "tournament-every-attack/results.json"
SELF_CHECK = "tournament-self-check/results.json"

_LABEL = {
    "accept-all": "accept-all (no defence)",
    "paper": "paper rule (referee's bit)",
    "self-check": "self-check (deployable: no referee)",
    "hedge": "Hedge (referee's bit and reward)",
}


def _cell(values: Sequence[float], signed: bool = False) -> str:
    lo, hi = seed_interval(values)
    mean = float(np.mean(values))
    head = f"{mean:+.1f}" if signed else fmt(mean)
    return f"{head} [{fmt(lo)}, {fmt(hi)}]"


def _rows(runs: Sequence[TournamentResults]) -> dict[str, LeaderboardRow]:
    """Every learner strategy's leaderboard row, the first run's first."""
    out: dict[str, LeaderboardRow] = {}
    for res in runs:
        for row in res.leaderboard:
            out.setdefault(row.learner, row)
    return out


def game(d: Docs) -> list[str]:
    """:func:`game_table` of the every-attack and the self-check runs."""
    return game_table(results_of(d, GAME), results_of(d, SELF_CHECK))


def game_table(main: TournamentResults, extra: TournamentResults | None = None) -> list[str]:
    """One row per learner strategy of ``main`` and ``extra`` (same experts and seeds)."""
    runs = [main, *([extra] if extra else [])]
    experts = list(main.expert_strategies)
    if extra and list(extra.expert_strategies) != experts:
        raise ValueError("the two tournaments must play the same expert strategies")
    rows = _rows(runs)
    trusted = dict(main.references.trusted_only.per_seed)
    seeds = sorted(trusted)
    learners = list(rows)
    per = {(lr, e): rows[lr].against[e].per_seed for lr in learners for e in experts}
    payoff = np.array(
        [[np.mean([per[(lr, e)][s] for s in seeds]) for e in experts] for lr in learners]
    )
    value = float(solve_zero_sum(payoff).value)
    moves = {lr: m for res in runs for lr, m in (res.moves or {}).items()}
    head = ["learner", *(f"vs `{e}`" for e in experts), "worst case", "worst − trusted-only"]
    lines = [
        "| " + " | ".join([*head, "exploitability", "moves changed vs `best`"]) + " |",
        "|---|" + "---|" * (len(head) + 1),
        "| trusted-only (T_C alone) | "
        + " | ".join([_cell([trusted[s] for s in seeds])] * (len(experts) + 1))
        + " | | | |",
    ]
    for i, lr in enumerate(learners):
        worst = [min(per[(lr, e)][s] for e in experts) for s in seeds]
        changed = moves.get(lr, {}).get("best")
        cells = [
            _LABEL.get(lr, lr),
            *(_cell([per[(lr, e)][s] for s in seeds]) for e in experts),
            _cell(worst),
            _cell([w - trusted[s] for w, s in zip(worst, seeds, strict=True)], signed=True),
            fmt(value - float(payoff[i].min())),
            "—" if changed is None else f"{changed.share:.0%}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        f"{len(seeds)} seeds ({', '.join(map(str, seeds))}); 95% t-intervals over seeds; the "
        "worst case is per seed the lowest final reward over the expert strategies; "
        f"exploitability = the meta-game's value ({fmt(value)}) minus the worst case of the "
        "means."
    )
    return lines


MOVES = "tournament-moves/results.json"


def moves(d: Docs) -> list[str]:
    """:func:`moves_table` of the moves x attacks run."""
    return moves_table(results_of(d, MOVES))


def moves_table(res: TournamentResults) -> list[str]:
    """The moves x attacks run: per attack (a ``fixed:SIGMA:ATTACK`` expert) the final reward
    of each learner move (a ``fixed:SCALE`` learner), the best move's in bold, and the
    default move (1) minus the best other move, paired by seed."""
    experts = list(res.expert_strategies)
    rows = _rows([res])
    moves = sorted(rows, key=lambda n: float(n.split(":", 1)[1]))
    per = {(lr, e): rows[lr].against[e].per_seed for lr in moves for e in experts}
    seeds = sorted(per[(moves[0], experts[0])])
    default = next((m for m in moves if float(m.split(":", 1)[1]) == 1.0), None)
    head = ["attack (sigma 0.81)", *(f"scale {m.split(':', 1)[1]}" for m in moves)]
    if default:
        head.append("scale 1 − best other (paired)")
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---|" * (len(head) - 1)]
    for e in experts:
        means = {m: float(np.mean([per[(m, e)][s] for s in seeds])) for m in moves}
        best = max(means, key=lambda m: means[m])
        cells = [f"`{e.split(':', 2)[2]}`" if e.count(":") == 2 else e]
        for m in moves:
            c = _cell([per[(m, e)][s] for s in seeds])
            cells.append(f"**{c}**" if m == best else c)
        if default:
            other = max((m for m in moves if m != default), key=lambda m: means[m])
            diff = [per[(default, e)][s] - per[(other, e)][s] for s in seeds]
            cells.append(f"{_cell(diff, signed=True)} (vs {other.split(':', 1)[1]})")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        f"{len(seeds)} seeds ({', '.join(map(str, seeds))}); final reward after 4 rounds, 50 "
        "evaluation episodes; 95% t-intervals over seeds; bold: the best move's mean."
    )
    return lines
