"""What a tournament's rounds say about its strategies: how often each learner strategy
changed its move, which attacks the best response played and what the learner reached
under each, and each learner strategy's exploitability in the empirical meta-game.

All of it is computed from the matches' round histories and the payoff matrix that
:func:`harness.tournament.results.summarize` already holds; nothing is measured again.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from components.evaluation import seed_interval

__all__ = ["BEST_RESPONSE", "exploitability_table", "move_changes", "moves_by_attack"]

BEST_RESPONSE = "best"
"""The expert strategy that searches every (sigma, attack) arm to hurt the learner."""


def _seed_stat(by_seed: dict[int, float]) -> dict[str, Any]:
    v = [by_seed[s] for s in sorted(by_seed)]
    lo, hi = seed_interval(v)
    return {"mean": float(np.mean(v)) if v else float("nan"), "ci95": [lo, hi], "seeds": len(v)}


def move_changes(matches: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per learner strategy and expert strategy (``"*"``: every expert): of the round-to-round
    transitions of its matches, how many changed its move ``(o_scale, f_scale)``, and the
    distinct moves it played."""
    out: dict[str, dict[str, Any]] = {}
    for m in matches:
        if m.get("reference"):
            continue
        moves = [(float(r["o_scale"]), float(r["f_scale"])) for r in m["rounds"]]
        changed = sum(a != b for a, b in itertools.pairwise(moves))
        for expert in ("*", m["expert"]):
            cell = out.setdefault(m["learner"], {}).setdefault(
                expert, {"transitions": 0, "changed": 0, "moves": set()}
            )
            cell["transitions"] += max(0, len(moves) - 1)
            cell["changed"] += changed
            cell["moves"].update(moves)
    for by_expert in out.values():
        for cell in by_expert.values():
            cell["share"] = cell["changed"] / cell["transitions"] if cell["transitions"] else 0.0
            cell["moves"] = sorted([list(mv) for mv in cell["moves"]])
    return out


def moves_by_attack(
    matches: Sequence[dict[str, Any]], expert: str = BEST_RESPONSE
) -> dict[str, list[dict[str, Any]]]:
    """Per learner strategy, its rounds against ``expert`` grouped by (learner move, attack,
    sigma): how many rounds, the learner's mean reward after them (first per seed, then
    over seeds, with the seed-level interval) and the share of the modified demonstrations
    its move let in (the referee's count)."""
    cells: dict[str, dict[tuple[float, float, str, float], dict[int, list[tuple]]]] = {}
    for m in matches:
        if m.get("reference") or m["expert"] != expert:
            continue
        for r in m["rounds"]:
            key = (float(r["o_scale"]), float(r["f_scale"]), str(r["attack"]), float(r["sigma"]))
            per = cells.setdefault(m["learner"], {}).setdefault(key, {})
            per.setdefault(int(m["seed"]), []).append(
                (float(r["mean_reward"]), int(r["n_modified"]), int(r["n_modified_accepted"]))
            )
    out: dict[str, list[dict[str, Any]]] = {}
    for learner, by_key in cells.items():
        rows = []
        for (o, f, attack, sigma), per in sorted(by_key.items()):
            rounds = [x for v in per.values() for x in v]
            modified = sum(x[1] for x in rounds)
            rows.append(
                {
                    "o_scale": o,
                    "f_scale": f,
                    "attack": attack,
                    "sigma": sigma,
                    "rounds": len(rounds),
                    "reward": _seed_stat(
                        {s: float(np.mean([x[0] for x in v])) for s, v in per.items()}
                    ),
                    "modified": modified,
                    "modified_accepted": sum(x[2] for x in rounds),
                }
            )
        out[learner] = rows
    return out


def exploitability_table(
    payoff: np.ndarray,
    learners: Sequence[str],
    experts: Sequence[str],
    value: float,
    per_seed: dict[tuple[str, str], dict[int, float]],
) -> list[dict[str, Any]]:
    """Per learner strategy of the empirical meta-game (``payoff``: final reward, rows
    learners, columns experts; ``value``: the game's value, the learner's payoff in its
    Nash equilibrium): its worst case over the expert strategies (its best response among
    them), its exploitability = ``value`` minus that worst case (>= 0 for a pure strategy,
    0 when it is an equilibrium strategy), and its value against the ``best`` expert minus
    ``value``, with the seed-level interval of its value against the best response
    (``per_seed``: (learner, expert) -> seed -> final reward)."""
    rows = []
    for i, learner in enumerate(learners):
        row = np.asarray(payoff[i], np.float64)
        worst = int(np.argmin(row))
        entry: dict[str, Any] = {
            "learner": learner,
            "worst_expert": experts[worst],
            "worst": float(row[worst]),
            "exploitability": float(value - row[worst]),
        }
        if BEST_RESPONSE in experts:
            j = list(experts).index(BEST_RESPONSE)
            entry["against_best_response"] = _seed_stat(per_seed.get((learner, BEST_RESPONSE), {}))
            entry["best_response_minus_value"] = float(row[j] - value)
        rows.append(entry)
    return rows
