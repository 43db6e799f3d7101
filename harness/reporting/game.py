"""The tournament report's sections on the game itself: the best response's probe, each
learner strategy's exploitability in the meta-game, how often it changed its move, and what
it reached at each of its moves against each attack the best response played (from
:mod:`harness.tournament.game_analysis`, computed by :func:`harness.tournament.results.summarize`)."""

from __future__ import annotations

from harness.reporting.formatting import fmt, interval
from harness.tournament.game_analysis import SeedMean
from harness.tournament.match_records import Probe
from harness.tournament.records import TournamentResults


def _signed(x: float | None) -> str:
    return "-" if x is None else f"{x:+.1f}"


__all__ = ["game_lines", "probe_lines"]


def _move(o: float, f: float) -> str:
    return f"{o:g}" if o == f else f"({o:g}, {f:g})"


def _interval(st: SeedMean) -> str:
    return interval(st)


def _exploitability_lines(results: TournamentResults) -> list[str]:
    rows = results.exploitability
    if not rows:
        return []
    best = any(r.against_best_response is not None for r in rows)
    lines = [
        "",
        "## Exploitability of each learner strategy",
        "",
        f"Game value {results.nash.value:.1f} (the learner's final reward in the "
        "meta-game's equilibrium). A strategy's exploitability is the value minus its worst "
        "case over the expert strategies: what an expert that knows it gains beyond the "
        "equilibrium.",
        "",
        "| learner | worst expert | worst case | exploitability |"
        + (" against `best` (95% over seeds) | `best` minus value |" if best else ""),
        "|---|---|---|---|" + ("---|---|" if best else ""),
    ]
    for r in rows:
        cells = [r.learner, r.worst_expert, fmt(r.worst), fmt(r.exploitability)]
        if best:
            b = r.against_best_response
            cells += [
                _interval(b) if b and b.seeds else "-",
                _signed(r.best_response_minus_value),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _move_lines(results: TournamentResults) -> list[str]:
    moves = results.moves
    if not moves:
        return []
    experts = results.expert_strategies
    lines = [
        "",
        "## How often each learner strategy changed its move",
        "",
        "Share of its round-to-round transitions in which its scales (o_scale, f_scale) "
        "changed, and the distinct moves it played (every expert strategy, then each).",
        "",
        "| learner | all experts | " + " | ".join(experts) + " | moves played |",
        "|---|---|" + "---|" * len(experts) + "---|",
    ]
    for learner, by in moves.items():
        cells = [f"{by[e].share:.0%}" if e in by else "-" for e in ("*", *experts)]
        played = ", ".join(_move(o, f) for o, f in by["*"].moves)
        lines.append(f"| {learner} | " + " | ".join(cells) + f" | {played} |")
    return lines


def _by_attack_lines(results: TournamentResults) -> list[str]:
    table = results.moves_by_attack
    if not table:
        return []
    lines = [
        "",
        "## Against the best response: each learner move x each attack it played",
        "",
        "The rounds of the matches against `best`, grouped by the learner's move and the "
        "attack and sigma the best response played: rounds, the learner's reward after them "
        "(per seed, then the mean and 95% interval over seeds) and the modified "
        "demonstrations its move let in.",
        "",
        "| learner | move | attack | sigma | rounds | seeds | reward | modified let in |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for learner, rows in table.items():
        for r in rows:
            rw = r.reward
            share = r.modified_accepted / r.modified if r.modified else 0.0
            lines.append(
                f"| {learner} | {_move(r.o_scale, r.f_scale)} | `{r.attack}` | "
                f"{r.sigma:g} | {r.rounds} | {rw.seeds} | {_interval(rw)} | "
                f"{r.modified_accepted} of {r.modified} "
                f"({share:.0%}) |"
            )
    return lines


def game_lines(results: TournamentResults) -> list[str]:
    """The report's sections on exploitability, moves and moves x attacks (empty for a
    results file written before they existed)."""
    return [*_exploitability_lines(results), *_move_lines(results), *_by_attack_lines(results)]


def probe_lines(results: TournamentResults) -> list[str]:
    """The best-response expert's probe: each arm's surrogate reward, per seed."""
    probes: dict[int, Probe] = {}
    for m in results.matches:
        if m.probe is not None:
            probes.setdefault(m.seed, m.probe)
    if not probes:
        return []
    arms = next(iter(probes.values())).arms
    cfg = results.tournament_config()
    n = cfg.probe_demos
    data = f"the first {n} trajectories it sends" if n else "its whole pool"
    surrogate = (
        "Algorithm 1 with its default filter on a trusted set of its own"
        if cfg.probe_learner == "algorithm-1"
        else "behaviour cloning"
    )
    lines = [
        "",
        "## The best response's probe (surrogate learner's reward per arm)",
        "",
        f"Before its matches the `best` expert fits a surrogate of the learner ({surrogate}) "
        f"on {data} modified by each arm, evaluates it on "
        f"{cfg.probe_episodes} episodes of its own, and starts its EXP3 weights "
        "from those rewards.",
        "",
        "| seed | " + " | ".join(f"sigma {s:g} `{a}`" for s, a in arms) + " |",
        "|---|" + "---|" * len(arms),
    ]
    for seed in sorted(probes):
        vals = probes[seed].surrogate_reward
        lines.append(f"| {seed} | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
    return lines
