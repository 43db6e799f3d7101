"""The README's table of the default tournament (``docs/tournament-every-attack``, the
robust learner against a best response over every attack) with the deployable learner
(``docs/tournament-self-check``, the same seeds and experts): each learner strategy's final
reward against each expert strategy, its worst case over them, paired with trusted-only,
its exploitability in the meta-game of both runs together, and how often it changed its
move against the best response. Registered in :data:`harness.readme_tables.TABLES`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from components.evaluation import seed_interval
from components.metagame import solve_zero_sum
from harness.formatting import fmt

__all__ = ["GAME", "SELF_CHECK", "game_table"]

GAME = "tournament-every-attack/results.json"
SELF_CHECK = "tournament-self-check/results.json"

Doc = dict[str, Any]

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


def _rows(docs: Sequence[Doc]) -> dict[str, Doc]:
    """Every learner strategy's leaderboard row, the first run's first."""
    out: dict[str, Doc] = {}
    for doc in docs:
        for row in doc["leaderboard"]:
            out.setdefault(row["learner"], row)
    return out


def game_table(main: Doc, extra: Doc | None = None) -> list[str]:
    """One row per learner strategy of ``main`` and ``extra`` (same experts and seeds)."""
    docs = [main, *([extra] if extra else [])]
    experts = list(main["expert_strategies"])
    if extra and list(extra["expert_strategies"]) != experts:
        raise ValueError("the two tournaments must play the same expert strategies")
    rows = _rows(docs)
    trusted = {int(k): v for k, v in main["references"]["trusted_only"]["per_seed"].items()}
    seeds = sorted(trusted)
    learners = list(rows)
    per = {
        (lr, e): {int(k): v for k, v in rows[lr]["against"][e]["per_seed"].items()}
        for lr in learners
        for e in experts
    }
    payoff = np.array(
        [[np.mean([per[(lr, e)][s] for s in seeds]) for e in experts] for lr in learners]
    )
    value = float(solve_zero_sum(payoff).value)
    moves = {lr: m for doc in docs for lr, m in doc.get("moves", {}).items()}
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
            "—" if changed is None else f"{changed['share']:.0%}",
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
