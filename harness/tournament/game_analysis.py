"""What a tournament's rounds say about its strategies: how often each learner strategy
changed its move, which attacks the best response played and what the learner reached
under each, and each learner strategy's exploitability in the empirical meta-game (the
records of each, and their ``results.json`` form).

All of it is computed from the matches' round histories and the payoff matrix that
:func:`harness.tournament.results.summarize` already holds; nothing is measured again.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from components.evaluation import seed_interval
from harness.tournament.match_records import MatchSummary

__all__ = [
    "BEST_RESPONSE",
    "ExploitabilityRow",
    "MoveAttack",
    "MoveChanges",
    "SeedMean",
    "exploitability_table",
    "move_changes",
    "moves_by_attack",
]

BEST_RESPONSE = "best"
"""The expert strategy that searches every (sigma, attack) arm to hurt the learner."""

Json = dict[str, Any]


@dataclasses.dataclass(frozen=True)
class SeedMean:
    """A mean over seeds with its seed-level 95% interval and how many seeds it has."""

    mean: float
    ci95: tuple[float, float]
    seeds: int

    @classmethod
    def of(cls, by_seed: Mapping[int, float]) -> SeedMean:
        v = [by_seed[s] for s in sorted(by_seed)]
        lo, hi = seed_interval(v)
        return cls(float(np.mean(v)) if v else float("nan"), (lo, hi), len(v))

    def to_json(self) -> Json:
        return {"mean": self.mean, "ci95": list(self.ci95), "seeds": self.seeds}

    @classmethod
    def from_json(cls, d: Json) -> SeedMean:
        return cls(d["mean"], (d["ci95"][0], d["ci95"][1]), d["seeds"])


@dataclasses.dataclass(frozen=True)
class MoveChanges:
    """Of a learner strategy's round-to-round transitions (against one expert strategy, or
    all), how many changed its move (o_scale, f_scale), their share and the moves played."""

    transitions: int
    changed: int
    moves: tuple[tuple[float, float], ...]
    share: float

    def to_json(self) -> Json:
        return {
            "transitions": self.transitions,
            "changed": self.changed,
            "moves": [list(mv) for mv in self.moves],
            "share": self.share,
        }

    @classmethod
    def from_json(cls, d: Json) -> MoveChanges:
        moves = tuple((o, f) for o, f in d["moves"])
        return cls(d["transitions"], d["changed"], moves, d["share"])


@dataclasses.dataclass(frozen=True)
class MoveAttack:
    """A learner strategy's rounds against the best response at one (move, attack, sigma):
    how many, the reward after them over seeds and the modified demonstrations let in."""

    o_scale: float
    f_scale: float
    attack: str
    sigma: float
    rounds: int
    reward: SeedMean
    modified: int
    modified_accepted: int

    def to_json(self) -> Json:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {**out, "reward": self.reward.to_json()}

    @classmethod
    def from_json(cls, d: Json) -> MoveAttack:
        values = {f.name: d[f.name] for f in dataclasses.fields(cls)}
        return cls(**{**values, "reward": SeedMean.from_json(d["reward"])})


@dataclasses.dataclass(frozen=True)
class ExploitabilityRow:
    """A learner strategy in the meta-game: its worst case over the expert strategies, the
    game's value minus it, and (with a ``best`` expert) its value against the best response
    over seeds and that minus the game's value."""

    learner: str
    worst_expert: str
    worst: float
    exploitability: float
    against_best_response: SeedMean | None = None
    best_response_minus_value: float | None = None

    def to_json(self) -> Json:
        out: Json = {
            "learner": self.learner,
            "worst_expert": self.worst_expert,
            "worst": self.worst,
            "exploitability": self.exploitability,
        }
        if self.against_best_response is not None:
            out["against_best_response"] = self.against_best_response.to_json()
            out["best_response_minus_value"] = self.best_response_minus_value
        return out

    @classmethod
    def from_json(cls, d: Json) -> ExploitabilityRow:
        best = d.get("against_best_response")
        return cls(
            d["learner"],
            d["worst_expert"],
            d["worst"],
            d["exploitability"],
            None if best is None else SeedMean.from_json(best),
            None if best is None else d["best_response_minus_value"],
        )


def move_changes(matches: Sequence[MatchSummary]) -> dict[str, dict[str, MoveChanges]]:
    """Per learner strategy and expert strategy (``"*"``: every expert): of the round-to-round
    transitions of its matches, how many changed its move ``(o_scale, f_scale)``, and the
    distinct moves it played."""
    counts: dict[str, dict[str, tuple[int, int, set[tuple[float, float]]]]] = {}
    for m in matches:
        if m.reference:
            continue
        moves = [(float(r.o_scale), float(r.f_scale)) for r in m.rounds]
        changed = sum(a != b for a, b in itertools.pairwise(moves))
        for expert in ("*", m.expert):
            by_expert = counts.setdefault(m.learner, {})
            transitions, n_changed, seen = by_expert.get(expert, (0, 0, set()))
            seen.update(moves)
            by_expert[expert] = (transitions + max(0, len(moves) - 1), n_changed + changed, seen)
    return {
        learner: {
            expert: MoveChanges(
                transitions=t,
                changed=c,
                moves=tuple(sorted(seen)),
                share=c / t if t else 0.0,
            )
            for expert, (t, c, seen) in by_expert.items()
        }
        for learner, by_expert in counts.items()
    }


def moves_by_attack(
    matches: Sequence[MatchSummary], expert: str = BEST_RESPONSE
) -> dict[str, list[MoveAttack]]:
    """Per learner strategy, its rounds against ``expert`` grouped by (learner move, attack,
    sigma): how many rounds, the learner's mean reward after them (first per seed, then
    over seeds, with the seed-level interval) and the share of the modified demonstrations
    its move let in (the referee's count)."""
    cells: dict[str, dict[tuple[float, float, str, float], dict[int, list[tuple]]]] = {}
    for m in matches:
        if m.reference or m.expert != expert:
            continue
        for r in m.rounds:
            key = (float(r.o_scale), float(r.f_scale), str(r.attack), float(r.sigma))
            per = cells.setdefault(m.learner, {}).setdefault(key, {})
            per.setdefault(int(m.seed), []).append(
                (float(r.mean_reward), int(r.n_modified), int(r.n_modified_accepted))
            )
    out: dict[str, list[MoveAttack]] = {}
    for learner, by_key in cells.items():
        rows = []
        for (o, f, attack, sigma), per in sorted(by_key.items()):
            rounds = [x for v in per.values() for x in v]
            rows.append(
                MoveAttack(
                    o_scale=o,
                    f_scale=f,
                    attack=attack,
                    sigma=sigma,
                    rounds=len(rounds),
                    reward=SeedMean.of(
                        {s: float(np.mean([x[0] for x in v])) for s, v in per.items()}
                    ),
                    modified=sum(x[1] for x in rounds),
                    modified_accepted=sum(x[2] for x in rounds),
                )
            )
        out[learner] = rows
    return out


def exploitability_table(
    payoff: np.ndarray,
    learners: Sequence[str],
    experts: Sequence[str],
    value: float,
    per_seed: Mapping[tuple[str, str], Mapping[int, float]],
) -> list[ExploitabilityRow]:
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
        best = against = None
        if BEST_RESPONSE in experts:
            j = list(experts).index(BEST_RESPONSE)
            against = SeedMean.of(per_seed.get((learner, BEST_RESPONSE), {}))
            best = float(row[j] - value)
        rows.append(
            ExploitabilityRow(
                learner=learner,
                worst_expert=experts[worst],
                worst=float(row[worst]),
                exploitability=float(value - row[worst]),
                against_best_response=against,
                best_response_minus_value=best,
            )
        )
    return rows
