"""The typed records of a tournament's results and their ``results.json`` form (written by
``to_json``, read back by ``from_json`` and :func:`load_results`)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Self

import numpy as np

from components.evaluation import seed_interval
from harness.tournament.config import TournamentConfig
from harness.tournament.game_analysis import ExploitabilityRow, MoveAttack, MoveChanges
from harness.tournament.match_records import MatchSummary

__all__ = [
    "PAYOFF_NOTE",
    "SCHEMA_VERSION",
    "Curve",
    "LeaderboardRow",
    "MissingResultsField",
    "Nash",
    "NashBootstrap",
    "References",
    "ResultsError",
    "RunFacts",
    "SeedStat",
    "TournamentResults",
    "VersusStat",
    "load_results",
]

SCHEMA_VERSION = 1
"""The layout of ``results.json`` this version writes and reads (its ``schema_version``)."""

PAYOFF_NOTE = (
    "final reward (mean over seeds) of each learner strategy (rows) against each "
    "expert strategy (columns)"
)
"""What ``payoff_matrix`` holds, as results.json says it (its ``payoff`` key)."""

Json = dict[str, Any]


class ResultsError(ValueError):
    """A results file this version cannot read: one line naming the file and the problem."""


class MissingResultsField(ResultsError, KeyError):
    """A results file that lacks a field: a :class:`ResultsError`, and a ``KeyError`` (a
    lookup that failed) for the callers that report missing fields as such."""

    def __str__(self) -> str:
        return str(self.args[0])


def _pair(v: Sequence[float]) -> tuple[float, float]:
    lo, hi = v
    return (lo, hi)


@dataclasses.dataclass(frozen=True)
class SeedStat:
    """A value over seeds: its mean, the 95% t-interval of the seed values and each seed's."""

    mean: float
    ci95: tuple[float, float]
    per_seed: Mapping[int, float]

    @classmethod
    def of(cls, values: Mapping[int, float]) -> SeedStat:
        seeds = sorted(values)
        v = [values[s] for s in seeds]
        return cls(
            mean=float(np.mean(v)) if v else float("nan"),
            ci95=_pair(list(seed_interval(v))),
            per_seed={s: float(values[s]) for s in seeds},
        )

    def to_json(self) -> Json:
        return {
            "mean": self.mean,
            "ci95": list(self.ci95),
            "per_seed": {str(s): v for s, v in self.per_seed.items()},
        }

    @classmethod
    def from_json(cls, d: Json) -> SeedStat:
        return cls(d["mean"], _pair(d["ci95"]), {int(k): v for k, v in d["per_seed"].items()})


@dataclasses.dataclass(frozen=True)
class VersusStat(SeedStat):
    """A learner strategy's final reward against one expert strategy, and (where the seeds
    have a trusted-only reference) minus trusted-only's, paired by seed."""

    minus_trusted_only: SeedStat | None = None

    def to_json(self) -> Json:
        out = super().to_json()
        if self.minus_trusted_only is not None:
            out["minus_trusted_only"] = self.minus_trusted_only.to_json()
        return out

    @classmethod
    def from_json(cls, d: Json) -> VersusStat:
        base = SeedStat.from_json(d)
        minus = d.get("minus_trusted_only")
        return cls(
            base.mean,
            base.ci95,
            base.per_seed,
            None if minus is None else SeedStat.from_json(minus),
        )


@dataclasses.dataclass(frozen=True)
class LeaderboardRow:
    """A learner strategy over all its matches: its final reward over seeds (each seed's
    mean over the expert strategies), mean reward over the rounds (bootstrap interval),
    win rate, worst case over the expert strategies and its value against each."""

    learner: str
    final_reward: SeedStat
    mean_reward: float
    ci95: tuple[float, float]
    learner_win_rate: float
    matches: int
    worst_expert: str
    worst_final_reward: float
    against: Mapping[str, VersusStat]
    minus_trusted_only: SeedStat | None = None

    def to_json(self) -> Json:
        out: Json = {
            "learner": self.learner,
            "final_reward": self.final_reward.to_json(),
            "mean_reward": self.mean_reward,
            "ci95": list(self.ci95),
            "learner_win_rate": self.learner_win_rate,
            "matches": self.matches,
            "worst_expert": self.worst_expert,
            "worst_final_reward": self.worst_final_reward,
            "against": {e: v.to_json() for e, v in self.against.items()},
        }
        if self.minus_trusted_only is not None:
            out["minus_trusted_only"] = self.minus_trusted_only.to_json()
        return out

    @classmethod
    def from_json(cls, d: Json) -> LeaderboardRow:
        minus = d.get("minus_trusted_only")
        return cls(
            learner=d["learner"],
            final_reward=SeedStat.from_json(d["final_reward"]),
            mean_reward=d["mean_reward"],
            ci95=_pair(d["ci95"]),
            learner_win_rate=d["learner_win_rate"],
            matches=d["matches"],
            worst_expert=d["worst_expert"],
            worst_final_reward=d["worst_final_reward"],
            against={e: VersusStat.from_json(v) for e, v in d["against"].items()},
            minus_trusted_only=None if minus is None else SeedStat.from_json(minus),
        )


@dataclasses.dataclass(frozen=True)
class References:
    """The references' final evaluations per seed: T_C's policy alone, and the clean
    learner (sigma 0 against accept-all) of the same size."""

    trusted_only: SeedStat
    clean: SeedStat

    def to_json(self) -> Json:
        return {"trusted_only": self.trusted_only.to_json(), "clean": self.clean.to_json()}

    @classmethod
    def from_json(cls, d: Json) -> References:
        return cls(SeedStat.from_json(d["trusted_only"]), SeedStat.from_json(d["clean"]))


@dataclasses.dataclass(frozen=True)
class NashBootstrap:
    """The meta-game's equilibrium over resamples of the seeds: how often its support is
    that of all seeds, the value's 95% interval and how often each strategy is in it."""

    seeds: tuple[int, ...]
    resamples: int
    support_stable: float
    value_ci95: tuple[float, float]
    learner_in_support: Mapping[str, float]
    expert_in_support: Mapping[str, float]

    def to_json(self) -> Json:
        return {
            "seeds": list(self.seeds),
            "resamples": self.resamples,
            "support_stable": self.support_stable,
            "value_ci95": list(self.value_ci95),
            "learner_in_support": dict(self.learner_in_support),
            "expert_in_support": dict(self.expert_in_support),
        }

    @classmethod
    def from_json(cls, d: Json) -> NashBootstrap:
        return cls(
            tuple(d["seeds"]),
            d["resamples"],
            d["support_stable"],
            _pair(d["value_ci95"]),
            dict(d["learner_in_support"]),
            dict(d["expert_in_support"]),
        )


@dataclasses.dataclass(frozen=True)
class Nash:
    """The empirical meta-game's equilibrium (zero-sum on the final reward): each side's
    mixed strategy, the game's value, the solution's exploitability and, for 2 seeds or
    more, its bootstrap over seeds."""

    learner: Mapping[str, float]
    expert: Mapping[str, float]
    value: float
    exploitability: float
    bootstrap: NashBootstrap | None

    def to_json(self) -> Json:
        return {
            "learner": dict(self.learner),
            "expert": dict(self.expert),
            "value": self.value,
            "exploitability": self.exploitability,
            "bootstrap": None if self.bootstrap is None else self.bootstrap.to_json(),
        }

    @classmethod
    def from_json(cls, d: Json) -> Nash:
        boot = d["bootstrap"]
        return cls(
            dict(d["learner"]),
            dict(d["expert"]),
            d["value"],
            d["exploitability"],
            None if boot is None else NashBootstrap.from_json(boot),
        )


@dataclasses.dataclass(frozen=True)
class Curve:
    """Mean reward per round over seeds, with the seed-level 95% interval (lo, hi)."""

    mean: tuple[float, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def to_json(self) -> Json:
        return {"mean": list(self.mean), "lo": list(self.lo), "hi": list(self.hi)}

    @classmethod
    def from_json(cls, d: Json) -> Curve:
        return cls(tuple(d["mean"]), tuple(d["lo"]), tuple(d["hi"]))


@dataclasses.dataclass(frozen=True)
class RunFacts:
    """How the run went: its wall time (after ``ray.init``), rounds per minute, the
    cluster's CPUs, the machine (:func:`harness.reporting.provenance.run_platform`), the
    messages recorded, the actor faults it recovered from and, for a resumed run, the
    rounds it kept from the interrupted one."""

    wall_seconds: float
    rounds_per_minute: float
    cluster_cpus: int
    platform: Mapping[str, Any]
    recorded_messages: int
    actor_faults_recovered: int
    resumed_rounds: int | None = None

    def to_json(self) -> Json:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if self.resumed_rounds is None:
            del out["resumed_rounds"]
        return {**out, "platform": dict(self.platform)}

    @classmethod
    def from_json(cls, d: Json) -> RunFacts:
        values = {f.name: d[f.name] for f in dataclasses.fields(cls) if f.name != "resumed_rounds"}
        return cls(**values, resumed_rounds=d.get("resumed_rounds"))


def _matrix(rows: Sequence[Sequence[float]]) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(r) for r in rows)


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


@dataclasses.dataclass(frozen=True)
class TournamentResults:
    """A tournament's results (``results.json``): the configuration it played, the
    leaderboard of learner strategies, the references, the payoff and win-rate matrices
    (rows: learner strategies, columns: expert strategies), the meta-game's equilibrium,
    the learning curves, the game's analysis (:mod:`harness.tournament.game_analysis`;
    None in a file written before it existed), every match and how the run went (None
    until the run adds it). ``config``: :meth:`TournamentConfig.to_dict` as the run wrote
    it (a file keeps the keys of the version that wrote it; see
    :meth:`tournament_config`). ``out``: the run's directory (not in the file)."""

    config: Mapping[str, Any]
    expert_strategies: tuple[str, ...]
    learner_strategies: tuple[str, ...]
    leaderboard: tuple[LeaderboardRow, ...]
    references: References
    payoff_matrix: tuple[tuple[float, ...], ...]
    round_payoff_matrix: tuple[tuple[float, ...], ...]
    expert_win_rate_matrix: tuple[tuple[float, ...], ...]
    nash: Nash
    curves: Mapping[str, Curve]
    matches: tuple[MatchSummary, ...]
    moves: Mapping[str, Mapping[str, MoveChanges]] | None = None
    moves_by_attack: Mapping[str, tuple[MoveAttack, ...]] | None = None
    exploitability: tuple[ExploitabilityRow, ...] | None = None
    run: RunFacts | None = None
    payoff_note: str = PAYOFF_NOTE
    out: Path | None = None

    def tournament_config(self) -> TournamentConfig:
        """The configuration played (a key an older file lacks takes the value that
        version played, :meth:`TournamentConfig.from_dict`)."""
        return TournamentConfig.from_dict(dict(self.config))

    def to_json(self) -> Json:
        """The ``results.json`` document (its ``schema_version`` :data:`SCHEMA_VERSION`)."""
        out: Json = {
            "schema_version": SCHEMA_VERSION,
            "config": {k: _plain(v) for k, v in self.config.items()},
            "expert_strategies": list(self.expert_strategies),
            "learner_strategies": list(self.learner_strategies),
            "leaderboard": [row.to_json() for row in self.leaderboard],
            "references": self.references.to_json(),
            "payoff_matrix": [list(r) for r in self.payoff_matrix],
            "payoff": self.payoff_note,
            "round_payoff_matrix": [list(r) for r in self.round_payoff_matrix],
            "expert_win_rate_matrix": [list(r) for r in self.expert_win_rate_matrix],
            "nash": self.nash.to_json(),
            "curves": {name: c.to_json() for name, c in self.curves.items()},
        }
        if self.moves is not None:
            out["moves"] = {
                lr: {e: c.to_json() for e, c in by.items()} for lr, by in self.moves.items()
            }
        if self.moves_by_attack is not None:
            out["moves_by_attack"] = {
                lr: [r.to_json() for r in rows] for lr, rows in self.moves_by_attack.items()
            }
        if self.exploitability is not None:
            out["exploitability"] = [r.to_json() for r in self.exploitability]
        out["matches"] = [m.to_json() for m in self.matches]
        if self.run is not None:
            out.update(self.run.to_json())
        return out

    @classmethod
    def from_json(cls, doc: Mapping[str, Any], source: str | Path = "results.json") -> Self:
        """The records of a ``results.json`` document (``source``: the file, for errors).
        Another schema version, or none: a :class:`ResultsError`; a field missing: a
        :class:`MissingResultsField`; one line each, naming ``source``."""
        version = doc.get("schema_version")
        if type(version) is not int or version != SCHEMA_VERSION:
            shown = "none" if version is None else json.dumps(version)
            raise ResultsError(
                f"{source}: results of schema version {shown}; this lfd-arena reads "
                f"version {SCHEMA_VERSION}"
            )
        try:
            return cls._read(doc)
        except KeyError as exc:
            raise MissingResultsField(
                f"{source}: results without the field {exc.args[0]!r} (every results.json "
                f"of schema version {SCHEMA_VERSION} has it)"
            ) from None
        except (TypeError, ValueError, AttributeError, IndexError) as exc:
            raise ResultsError(
                f"{source}: malformed results ({type(exc).__name__}: {exc})"
            ) from None

    @classmethod
    def _read(cls, d: Mapping[str, Any]) -> Self:
        moves, by_attack, expl = d.get("moves"), d.get("moves_by_attack"), d.get("exploitability")
        return cls(
            config=dict(d["config"]),
            expert_strategies=tuple(d["expert_strategies"]),
            learner_strategies=tuple(d["learner_strategies"]),
            leaderboard=tuple(LeaderboardRow.from_json(r) for r in d["leaderboard"]),
            references=References.from_json(d["references"]),
            payoff_matrix=_matrix(d["payoff_matrix"]),
            round_payoff_matrix=_matrix(d["round_payoff_matrix"]),
            expert_win_rate_matrix=_matrix(d["expert_win_rate_matrix"]),
            nash=Nash.from_json(d["nash"]),
            curves={name: Curve.from_json(c) for name, c in d["curves"].items()},
            matches=tuple(MatchSummary.from_json(m) for m in d["matches"]),
            moves=None
            if moves is None
            else {
                lr: {e: MoveChanges.from_json(c) for e, c in by.items()} for lr, by in moves.items()
            },
            moves_by_attack=None
            if by_attack is None
            else {
                lr: tuple(MoveAttack.from_json(r) for r in rows) for lr, rows in by_attack.items()
            },
            exploitability=None
            if expl is None
            else tuple(ExploitabilityRow.from_json(r) for r in expl),
            run=RunFacts.from_json(dict(d)),
            payoff_note=d["payoff"],
        )


def load_results(path: Path | str) -> TournamentResults:
    """The records of the ``results.json`` at ``path``; a file that is missing, unreadable,
    not JSON or not results of this version: a one-line :class:`ResultsError` naming it."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ResultsError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultsError(f"{path}: cannot read it: {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ResultsError(f"{path}: not a JSON object")
    return TournamentResults.from_json(doc, source=path)
