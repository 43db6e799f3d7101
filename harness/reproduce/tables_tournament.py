"""The generated tables of the tournament runs: the leaderboard, the learning curves, the
learner's memory and Figure 3 (``results/tournament*``, ``results/figure3``)."""

from __future__ import annotations

from collections.abc import Mapping

from components.evaluation import seed_interval
from components.strategies import fixed_sigma_of
from harness.reporting.formatting import MeanCI, interval
from harness.reporting.formatting import fmt as _fmt
from harness.reproduce.markdown import Docs, bold, header, signed, table_row
from harness.tournament.records import LeaderboardRow, SeedStat, TournamentResults

__all__ = [
    "AGGREGATE",
    "FIGURE3",
    "TOURNAMENT",
    "curves",
    "figure3",
    "leaderboard",
    "memory",
    "results_of",
]

TOURNAMENT = "tournament/results.json"
AGGREGATE = "tournament-aggregate/results.json"
FIGURE3 = "figure3/results.json"

_STRATEGY = {
    "paper": "paper rule",
    "hedge": "Hedge",
    "accept-all": "accept-all (no defence)",
}
"""How the README names the tournament's learner strategies."""
_EXPERT_NOTE = {"best": "best response"}


def results_of(d: Docs, rel: str) -> TournamentResults:
    """The tournament results at ``rel`` of ``d`` (a file of another schema version, or
    lacking a field: a one-line error naming it)."""
    return TournamentResults.from_json(d.json(rel), source=d.root / rel)


def _interval(st: SeedStat) -> str:
    return interval(st)


def _signed(st: SeedStat) -> str:
    return signed(st)


def _strategy(name: str) -> str:
    return _STRATEGY.get(name, name)


def _versus(expert: str, res: TournamentResults) -> str:
    note = _EXPERT_NOTE.get(expert)
    if expert == "fixed":
        note = f"{res.tournament_config().fixed_sigma:g}"
    return f"vs `{expert}`" + (f" ({note})" if note else "")


def leaderboard(d: Docs) -> list[str]:
    """The default tournament's leaderboard: final reward, minus trusted-only, and against
    each expert strategy (with the paired difference for the best strategy)."""
    res = results_of(d, TOURNAMENT)
    experts = list(res.expert_strategies)
    head = ["learner strategy", "final reward", "minus trusted-only"]
    lines = header(head + [_versus(e, res) for e in experts])
    for k, row in enumerate(res.leaderboard):
        diff = row.minus_trusted_only
        cells = [_strategy(row.learner), _interval(row.final_reward)]
        cells.append(_signed(diff) if diff else "")
        for e in experts:
            against = row.against[e]
            cell = _fmt(against.mean)
            if k == 0 and against.minus_trusted_only is not None:
                cell += f" ({_signed(against.minus_trusted_only)})"
            cells.append(cell)
        if k == 0:
            cells[:3] = [bold(c) for c in cells[:3]]
        lines.append(table_row(cells))
    for st, label in (
        (res.references.trusted_only, "trusted-only (reference)"),
        (res.references.clean, "clean learner, sigma 0 (reference)"),
    ):
        lines.append(
            table_row([f"*{label}*", _interval(st)] + [""] * (len(head) - 2 + len(experts)))
        )
    return lines


def curves(d: Docs) -> list[str]:
    """The learning curves (mean reward after each round): the learner strategies in
    leaderboard order, then the references."""
    res = results_of(d, TOURNAMENT)
    order = [r.learner for r in res.leaderboard if r.learner in res.curves]
    order += [name for name in res.curves if name not in order]
    rounds = max((len(c.mean) for c in res.curves.values()), default=0)
    lines = header(["learner strategy", *(f"r{k}" for k in range(rounds))])
    for name in order:
        values = [f"{v:.0f}" for v in res.curves[name].mean]
        lines.append(table_row([_strategy(name), *values, *[""] * (rounds - len(values))]))
    return lines


_MEMORY_VERSUS = {"hedge": ("paper", "best")}
"""Learner strategies whose memory cells also show the final reward against these experts."""
_MEMORY_NOTE = {"accept-all": "the same data either way; only the refits differ"}


def memory(d: Docs) -> list[str]:
    """Re-deciding (the default tournament) against aggregating (the same tournament with
    ``--memory aggregate``), on the seeds both played: every cell a mean over those seeds,
    the differences paired by seed."""
    redecide, aggregate = results_of(d, TOURNAMENT), results_of(d, AGGREGATE)
    for rel, res, memory in (
        (TOURNAMENT, redecide, "redecide"),
        (AGGREGATE, aggregate, "aggregate"),
    ):
        got = res.tournament_config().memory
        if got != memory:
            raise ValueError(
                f"{d.root / rel}: learner memory {got!r}, the README's table wants {memory!r}"
            )
    seeds = (set(r.tournament_config().seeds) for r in (redecide, aggregate))
    common = sorted(set.intersection(*seeds))
    if not common:
        raise ValueError(
            f"{d.root / TOURNAMENT} and {d.root / AGGREGATE} share no seed to compare on"
        )
    other = {r.learner: r for r in aggregate.leaderboard}
    memories = ("redecide (default)", "aggregate", "redecide - aggregate, paired by seed")
    lines = header(["learner strategy", *memories])
    for row in redecide.leaderboard:
        name = row.learner
        agg = other.get(name)
        cells = [_strategy(name), _with_versus(row, common)]
        if agg is None:
            cells += ["—", "—"]
        else:
            a, b = row.final_reward.per_seed, agg.final_reward.per_seed
            diffs = [a[s] - b[s] for s in common]
            diff = signed(MeanCI(sum(diffs) / len(diffs), seed_interval(diffs)))
            note = _MEMORY_NOTE.get(name)
            cells += [_with_versus(agg, common), diff + (f" ({note})" if note else "")]
        lines.append(table_row(cells))
    return lines


def _mean_on(per_seed: Mapping[int, float], seeds: list[int]) -> float:
    return sum(per_seed[s] for s in seeds) / len(seeds)


def _with_versus(row: LeaderboardRow, seeds: list[int]) -> str:
    cell = _fmt(_mean_on(row.final_reward.per_seed, seeds))
    shown = [e for e in _MEMORY_VERSUS.get(row.learner, ()) if e in row.against]
    if shown:
        cell += (
            " ("
            + ", ".join(f"vs `{e}` {_fmt(_mean_on(row.against[e].per_seed, seeds))}" for e in shown)
            + ")"
        )
    return cell


_FIGURE3_LABEL = {"paper": "paper rule (game-trained)"}
_HEADLINE_SIGMAS = (0.54, 0.81)
"""The sigmas of the targets: the best strategy's cells there show their interval, in bold."""


def figure3(d: Docs) -> list[str]:
    """Figure 3 through the game: the final reward against each fixed expert's sigma."""
    res = results_of(d, FIGURE3)
    sigma = {e: fixed_sigma_of(e) for e in res.expert_strategies}
    fixed = {e: s for e, s in sigma.items() if s is not None}
    order = sorted(fixed, key=lambda e: fixed[e])
    lines = header(["sigma_adv", *(f"{fixed[e]:g}" for e in order)])
    for k, row in enumerate(res.leaderboard):
        cells = [_FIGURE3_LABEL.get(row.learner, _strategy(row.learner))]
        for e in order:
            against = row.against[e]
            headline = k == 0 and fixed[e] in _HEADLINE_SIGMAS
            cells.append(bold(_interval(against)) if headline else _fmt(against.mean))
        lines.append(table_row(cells))
    trusted = res.references.trusted_only
    if order:
        lines.append(table_row(["trusted-only", _fmt(trusted.mean), *[""] * (len(order) - 1)]))
    return lines
