"""The Results tables of README.md, rendered from the JSON in ``results/`` (``lfd-arena regenerate --readme``)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from components.evaluation import seed_interval
from components.strategies import fixed_sigma_of
from harness.reporting.formatting import fmt as _fmt
from harness.reporting.formatting import interval as _interval
from harness.reproduce.tables_attacks import (
    AS_WRITTEN,
    EVERY_ATTACK,
    GUARD,
    every_attack_margins,
    every_attack_table,
    guard_table,
    with_variant,
)
from harness.reproduce.tables_game import GAME, MOVES, SELF_CHECK, game_table, moves_table
from harness.sweep import config as sweep_config
from harness.sweep.paper import PAPER_TABLE1

__all__ = ["TABLES", "Docs", "Table", "read_text", "render"]

_TOURNAMENT = "tournament/results.json"
_AGGREGATE = "tournament-aggregate/results.json"
_FIGURE3 = "figure3/results.json"
_HEADLINE = "sweep-headline/sweep.json"
_HEADLINE_REPORT = "sweep-headline/report.md"
_LOCALIZED = "sweep-localized-headline/sweep.json"
_EARLIER = "sweep-earlier-seeds/sweep.json"
_PAPER = "sweep-paper/sweep.json"
_PAPER_REPORT = "sweep-paper/report.md"

Doc = dict[str, Any]


class Docs:
    """The files of a ``results/`` directory, each read once; a missing or unreadable file is a
    one-line ValueError naming it."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._texts: dict[str, str] = {}
        self._docs: dict[str, Doc] = {}

    def text(self, rel: str) -> str:
        if rel not in self._texts:
            self._texts[rel] = read_text(self.root / rel, "a README table is rendered from it")
        return self._texts[rel]

    def json(self, rel: str) -> Doc:
        if rel not in self._docs:
            try:
                doc = json.loads(self.text(rel))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{self.root / rel}: not valid JSON ({exc})") from None
            if not isinstance(doc, dict):
                raise ValueError(f"{self.root / rel}: not a JSON object")
            self._docs[rel] = doc
        return self._docs[rel]


def read_text(path: Path, why: str) -> str:
    """A UTF-8 text file, exactly as stored (no newline translation); a one-line ValueError
    when it is missing or unreadable."""
    try:
        return path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file ({why})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read ({why}): {exc}") from None


@dataclasses.dataclass(frozen=True)
class Table:
    """One generated table of the README: the files under ``results/`` it is read from and the
    function that renders its lines."""

    name: str
    sources: tuple[str, ...]
    build: Callable[[Docs], list[str]]


def _row(cells: Iterable[str]) -> str:
    """A markdown table row; an empty cell is written ``| |``."""
    return "|" + "".join(f" {c} |" if c else " |" for c in cells)


def _header(cells: Sequence[str]) -> list[str]:
    return [_row(cells), "|" + "---|" * len(cells)]


def _signed(st: Doc) -> str:
    """A difference with its interval, its sign always shown: ``+50.7 [20.9, 80.5]``."""
    text = _interval(st)
    return text if text.startswith("-") else f"+{text}"


def _bold(text: str) -> str:
    return f"**{text}**" if text else text


def _ratio(x: float) -> str:
    return "1" if x == 1 else f"{x:.3f}"


_STRATEGY = {
    "paper": "paper rule",
    "hedge": "Hedge",
    "accept-all": "accept-all (no defence)",
}
"""How the README names the tournament's learner strategies."""
_VARIANT = {"no-defence": "no defence"}
"""How the README names the sweep's learner variants (others: as the sweep names them)."""
_EXPERT_NOTE = {"best": "best response"}


def _strategy(name: str) -> str:
    return _STRATEGY.get(name, name)


def _variant(name: str) -> str:
    return _VARIANT.get(name, name)


def _versus(expert: str, res: Doc) -> str:
    note = _EXPERT_NOTE.get(expert)
    if expert == "fixed" and "fixed_sigma" in res["config"]:
        note = f"{res['config']['fixed_sigma']:g}"
    return f"vs `{expert}`" + (f" ({note})" if note else "")


def _leaderboard(d: Docs) -> list[str]:
    """The default tournament's leaderboard: final reward, minus trusted-only, and against
    each expert strategy (with the paired difference for the best strategy)."""
    res = d.json(_TOURNAMENT)
    experts = list(res["expert_strategies"])
    head = ["learner strategy", "final reward", "minus trusted-only"]
    lines = _header(head + [_versus(e, res) for e in experts])
    for k, row in enumerate(res["leaderboard"]):
        diff = row.get("minus_trusted_only")
        cells = [_strategy(row["learner"]), _interval(row["final_reward"])]
        cells.append(_signed(diff) if diff else "")
        for e in experts:
            against = row["against"][e]
            cell = _fmt(against["mean"])
            if k == 0 and "minus_trusted_only" in against:
                cell += f" ({_signed(against['minus_trusted_only'])})"
            cells.append(cell)
        if k == 0:
            cells[:3] = [_bold(c) for c in cells[:3]]
        lines.append(_row(cells))
    for key, label in (
        ("trusted_only", "trusted-only (reference)"),
        ("clean", "clean learner, sigma 0 (reference)"),
    ):
        st = res.get("references", {}).get(key)
        if st:
            lines.append(
                _row([f"*{label}*", _interval(st)] + [""] * (len(head) - 2 + len(experts)))
            )
    return lines


def _curves(d: Docs) -> list[str]:
    """The learning curves (mean reward after each round): the learner strategies in
    leaderboard order, then the references."""
    res = d.json(_TOURNAMENT)
    curves: dict[str, Doc] = res["curves"]
    order = [r["learner"] for r in res["leaderboard"] if r["learner"] in curves]
    order += [name for name in curves if name not in order]
    rounds = max((len(c["mean"]) for c in curves.values()), default=0)
    lines = _header(["learner strategy", *(f"r{k}" for k in range(rounds))])
    for name in order:
        values = [f"{v:.0f}" for v in curves[name]["mean"]]
        lines.append(_row([_strategy(name), *values, *[""] * (rounds - len(values))]))
    return lines


_MEMORY_VERSUS = {"hedge": ("paper", "best")}
"""Learner strategies whose memory cells also show the final reward against these experts."""
_MEMORY_NOTE = {"accept-all": "the same data either way; only the refits differ"}


def _memory(d: Docs) -> list[str]:
    """Re-deciding (the default tournament) against aggregating (the same tournament with
    ``--memory aggregate``), on the seeds both played: every cell a mean over those seeds,
    the differences paired by seed."""
    redecide, aggregate = d.json(_TOURNAMENT), d.json(_AGGREGATE)
    for rel, doc, memory in (
        (_TOURNAMENT, redecide, "redecide"),
        (_AGGREGATE, aggregate, "aggregate"),
    ):
        got = doc["config"].get("memory")
        if got != memory:
            raise ValueError(
                f"{d.root / rel}: learner memory {got!r}, the README's table wants {memory!r}"
            )
    common = sorted(set(redecide["config"]["seeds"]) & set(aggregate["config"]["seeds"]))
    if not common:
        raise ValueError(
            f"{d.root / _TOURNAMENT} and {d.root / _AGGREGATE} share no seed to compare on"
        )
    on = [str(s) for s in common]
    other = {r["learner"]: r for r in aggregate["leaderboard"]}
    memories = ("redecide (default)", "aggregate", "redecide - aggregate, paired by seed")
    lines = _header(["learner strategy", *memories])
    for row in redecide["leaderboard"]:
        name = row["learner"]
        agg = other.get(name)
        cells = [_strategy(name), _with_versus(row, name, on)]
        if agg is None:
            cells += ["—", "—"]
        else:
            a, b = row["final_reward"]["per_seed"], agg["final_reward"]["per_seed"]
            diffs = [a[s] - b[s] for s in on]
            lo, hi = seed_interval(diffs)
            diff = _signed({"mean": sum(diffs) / len(diffs), "ci95": [lo, hi]})
            note = _MEMORY_NOTE.get(name)
            cells += [_with_versus(agg, name, on), diff + (f" ({note})" if note else "")]
        lines.append(_row(cells))
    return lines


def _mean_on(per_seed: Doc, seeds: list[str]) -> float:
    return sum(per_seed[s] for s in seeds) / len(seeds)


def _with_versus(row: Doc, name: str, seeds: list[str]) -> str:
    cell = _fmt(_mean_on(row["final_reward"]["per_seed"], seeds))
    shown = [e for e in _MEMORY_VERSUS.get(name, ()) if e in row["against"]]
    if shown:
        cell += (
            " ("
            + ", ".join(
                f"vs `{e}` {_fmt(_mean_on(row['against'][e]['per_seed'], seeds))}" for e in shown
            )
            + ")"
        )
    return cell


_FIGURE3_LABEL = {"paper": "paper rule (game-trained)"}
_HEADLINE_SIGMAS = (0.54, 0.81)
"""The sigmas of the targets: the best strategy's cells there show their interval, in bold."""


def _figure3(d: Docs) -> list[str]:
    """Figure 3 through the game: the final reward against each fixed expert's sigma."""
    res = d.json(_FIGURE3)
    sigma = {e: fixed_sigma_of(e) for e in res["expert_strategies"]}
    fixed = {e: s for e, s in sigma.items() if s is not None}
    order = sorted(fixed, key=lambda e: fixed[e])
    lines = _header(["sigma_adv", *(f"{fixed[e]:g}" for e in order)])
    for k, row in enumerate(res["leaderboard"]):
        cells = [_FIGURE3_LABEL.get(row["learner"], _strategy(row["learner"]))]
        for e in order:
            against = row["against"][e]
            headline = k == 0 and fixed[e] in _HEADLINE_SIGMAS
            cells.append(_bold(_interval(against)) if headline else _fmt(against["mean"]))
        lines.append(_row(cells))
    trusted = res.get("references", {}).get("trusted_only")
    if trusted and order:
        lines.append(_row(["trusted-only", _fmt(trusted["mean"]), *[""] * (len(order) - 1)]))
    return lines


def _over(doc: Doc) -> dict[tuple[float, str], Doc]:
    """(sigma, learner) -> the learner variant over seeds, for the sweep's main attack."""
    attack = doc["config"]["attack"]
    return {(r["sigma"], r["learner"]): r for r in doc["over_seeds"] if r["attack"] == attack}


def _paired(doc: Doc) -> dict[tuple[float, str, str], Doc]:
    attack = doc["config"]["attack"]
    return {(r["sigma"], r["a"], r["b"]): r for r in doc["paired"] if r["attack"] == attack}


def _variants(docs: Sequence[Doc]) -> list[str]:
    """The learner variants the sweeps hold, in the order of :data:`harness.sweep.config.LEARNERS`
    (read when called), then any other in the order the JSON first names it."""
    present = list(dict.fromkeys(name for doc in docs for (_, name) in _over(doc)))
    known = [n for n in sweep_config.LEARNERS if n in present]
    return known + [n for n in present if n not in known]


def _variant_cells(
    over: dict[tuple[float, str], Doc], sigma: float, names: Sequence[str], first: dict[str, str]
) -> list[str]:
    """One cell per variant, mean [95% CI]; a cell equal to the table's first row (a variant
    that never sees the demonstrations: trusted-only) shows its mean only. ``first`` is
    filled on the first call."""
    fill = not first
    cells = []
    for name in names:
        r = over.get((sigma, name))
        cell = "—" if r is None else _interval(r)
        if fill:
            first[name] = cell
        elif r is not None and cell == first.get(name):
            cell = _fmt(r["mean"])
        cells.append(cell)
    return cells


_HEADLINE_ROWS: tuple[tuple[str, float], ...] = (
    (_HEADLINE, 0.0),
    (_HEADLINE, 0.54),
    (_HEADLINE, 0.81),
    (_LOCALIZED, 0.54),
    (_LOCALIZED, 0.81),
)
_HEADLINE_PAIRS = (
    ("defended", "trusted-only"),
    ("defended", "no-defence"),
    ("repair", "trusted-only"),
)
"""The paired differences the headline table shows (those the JSON holds)."""
_FORM = {"trajectory": "whole trajectory", "partition": "localized"}


def _sweep_headline(d: Docs) -> list[str]:
    """The 10-seed headline: a column per learner variant in the sweeps, then the paired
    differences, for the clean row and sigma 0.54 / 0.81 of both attack forms."""
    docs = {rel: d.json(rel) for rel, _ in _HEADLINE_ROWS}
    names = _variants(list(docs.values()))
    held = {key[1:] for doc in docs.values() for key in _paired(doc)}
    pairs = [p for p in _HEADLINE_PAIRS if p in held]
    lines = _header(
        [
            "sigma_adv",
            "attack form",
            *(_variant(n) for n in names),
            *(f"{_variant(a)} - {_variant(b)}" for a, b in pairs),
        ]
    )
    first: dict[str, str] = {}
    for rel, sigma in _HEADLINE_ROWS:
        doc = docs[rel]
        locality = doc["config"].get("locality", "trajectory")
        form = "(clean)" if sigma == 0 else _FORM.get(locality, locality)
        paired = _paired(doc)
        cells = [f"{sigma:g}", form, *_variant_cells(_over(doc), sigma, names, first)]
        for a, b in pairs:
            r = paired.get((sigma, a, b))
            cells.append("—" if r is None else _signed(r))
        lines.append(_row(cells))
    return lines


@dataclasses.dataclass(frozen=True)
class _Pooled:
    mean: float
    std: float
    max: float
    min: float


def _pooled(doc: Doc, learner: str) -> dict[float, _Pooled]:
    """sigma -> Table 1's statistics over the pooled episodes of all seeds, from the points'
    per-seed statistics (population std, as the paper's). The median and the bootstrap
    interval of the pooled episodes cannot be had from these: see :func:`_report_table1`."""
    attack = doc["config"]["attack"]
    points: dict[float, list[Doc]] = {}
    for p in doc["points"]:
        if p["attack"] == attack and p["learner"] == learner:
            points.setdefault(p["sigma"], []).append(p)
    out = {}
    for sigma, ps in points.items():
        n = sum(p["episodes"] for p in ps)
        mean = sum(p["episodes"] * p["mean"] for p in ps) / n
        var = sum(p["episodes"] * (p["std"] ** 2 + (p["mean"] - mean) ** 2) for p in ps) / n
        out[sigma] = _Pooled(
            mean, math.sqrt(max(var, 0.0)), max(p["max"] for p in ps), min(p["min"] for p in ps)
        )
    return out


def _report_table1(
    d: Docs, rel: str, doc: Doc, sigmas: Iterable[float]
) -> dict[str, dict[str, str]]:
    """Table 1 of the sweep's ``report.md``: row label -> column -> cell. The median and the
    bootstrap interval of the pooled episodes are written there only (``sweep.json`` keeps
    per-seed statistics, not the episodes). The report must be of the run of ``doc``: the
    same seeds and wall time."""
    path, text = d.root / rel, d.text(rel)
    run = (f"seeds {list(doc['config']['seeds'])}.", f"Wall time {doc.get('wall_seconds')} s")
    if not all(mark in text for mark in run):
        raise ValueError(f"{path}: not the report of the run in sweep.json (seeds or wall time)")
    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in text.partition("## Table 1")[2].split("\n## ", 1)[0].splitlines()
        if line.startswith("|") and not line.startswith("|---")
    ]
    if not rows:
        raise ValueError(f"{path}: no Table 1")
    table = {cells[0]: dict(zip(rows[0], cells, strict=False)) for cells in rows[1:]}
    for sigma in sigmas:
        if not {"median", "95% CI"} <= set(table.get(_t1_label(sigma), ())):
            raise ValueError(
                f"{path}: Table 1 has no median and 95% CI at sigma {_t1_label(sigma)}"
            )
    return table


def _t1_label(sigma: float) -> str:
    return "Clean" if sigma == 0 else f"{sigma:g}"


def _paper(sigma: float, k: int) -> str:
    paper = PAPER_TABLE1.get(sigma)
    return "—" if paper is None else _fmt(paper[k])


def _table1(d: Docs) -> list[str]:
    """Table 1, no defence, beside the paper's: the whole-trajectory 10-seed run's episodes
    of all seeds pooled (median and interval: from its report, see :func:`_report_table1`)."""
    doc = d.json(_HEADLINE)
    pooled = _pooled(doc, "no-defence")
    report = _report_table1(d, _HEADLINE_REPORT, doc, pooled)
    head = ("sigma_adv", "average", "std", "median", "max", "min", "95% CI")
    lines = _header([*head, "paper average", "paper median"])
    for sigma in sorted(pooled):
        st, label = pooled[sigma], _t1_label(sigma)
        shown = report[label]
        cells = [label, _fmt(st.mean), _fmt(st.std), shown["median"], _fmt(st.max), _fmt(st.min)]
        lines.append(_row([*cells, shown["95% CI"], _paper(sigma, 0), _paper(sigma, 2)]))
    return lines


_PAPER_SCALE_VARIANTS = ("defended", "partition-rule", "trusted-only", "oracle")
"""The paper-scale table's learner columns (any other variant the sweep holds follows)."""


def _sweep_paper(d: Docs) -> list[str]:
    """The paper-scale sweep: no defence pooled as Table 1 (interval from its report), the
    paper's average, and the learner variants over seeds."""
    doc = d.json(_PAPER)
    pooled = _pooled(doc, "no-defence")
    report = _report_table1(d, _PAPER_REPORT, doc, pooled)
    over = _over(doc)
    present = _variants([doc])
    names = [n for n in _PAPER_SCALE_VARIANTS if n in present]
    names += [n for n in present if n not in names and n != "no-defence"]
    lines = _header(
        ["sigma_adv", f"{_variant('no-defence')} (ours, pooled)", "paper", *map(_variant, names)]
    )
    first: dict[str, str] = {}
    for sigma in sorted(pooled):
        label = _t1_label(sigma)
        cells = [label, f"{_fmt(pooled[sigma].mean)} {report[label]['95% CI']}", _paper(sigma, 0)]
        lines.append(_row(cells + _variant_cells(over, sigma, names, first)))
    return lines


_REPAIR_ROWS = ("partition-rule", "defended", "repair", "oracle")
"""The partition-repair table's rows (any other variant with detection counts follows)."""


def _detection(d: Docs, rel: str, label: str, keys: tuple[str, ...]) -> list[str]:
    """``keys`` (e.g. repair / recall / precision) of the modified partitions of the sweep
    ``rel``, per variant with detection counts and sigma > 0."""
    doc = d.json(rel)
    attack = doc["config"]["attack"]
    rows = {(r["learner"], r["sigma"]): r for r in doc["detection"] if r["attack"] == attack}
    sigmas = sorted({s for _, s in rows if s > 0})
    present = list(dict.fromkeys(name for name, _ in rows))
    names = [n for n in _REPAIR_ROWS if n in present]
    names += [n for n in sweep_config.LEARNERS if n in present and n not in names]
    names += [n for n in present if n not in names]
    lines = _header([f"{label}, sigma_adv", *(f"{s:g}" for s in sigmas)])
    for name in names:
        row_label = name if name == "oracle" else f"{name}: {' / '.join(keys)}"
        cells = [row_label]
        for s in sigmas:
            r = rows.get((name, s))
            cells.append("—" if r is None else " / ".join(_ratio(r[k]) for k in keys))
        lines.append(_row(cells))
    return lines


def _partition_repair(d: Docs) -> list[str]:
    """Repair / recall / precision of the localized attack's modified partitions, per sigma."""
    return _detection(d, _LOCALIZED, "localized", ("repair", "recall", "precision"))


def _detection_whole(d: Docs) -> list[str]:
    """Recall / precision against the whole-trajectory attack, per sigma."""
    return _detection(d, _HEADLINE, "whole trajectory", ("recall", "precision"))


_EARLIER_SETS = ("sweep", "sweep-pooled-all", "sweep-pooled")
"""The earlier confirmation sets (harness.seeds.CONFIRMATION_SEEDS) the earlier-seeds table
groups its seeds by, in this order."""


def _seed_range(seeds: Sequence[int]) -> str:
    s = sorted(seeds)
    return f"{s[0]}-{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else ",".join(map(str, s))


def _over_set(values: Sequence[float]) -> str:
    lo, hi = seed_interval(values)
    return _interval({"mean": sum(values) / len(values), "ci95": [lo, hi]})


def _sweep_earlier(d: Docs) -> list[str]:
    """The headline learner on the earlier confirmation sets, one row per set and sigma > 0:
    defended, trusted-only and the oracle over the set's seeds, the paired defended -
    trusted-only, and the lowest seed of defended (from the points of every seed)."""
    from harness.seeds import CONFIRMATION_SEEDS

    doc = d.json(_EARLIER)
    attack = doc["config"]["attack"]
    mean = {
        (p["sigma"], p["learner"], p["seed"]): p["mean"]
        for p in doc["points"]
        if p["attack"] == attack
    }
    run_seeds = list(doc["config"]["seeds"])
    sets = [[s for s in run_seeds if s in CONFIRMATION_SEEDS[name]] for name in _EARLIER_SETS]
    sets = [group for group in sets if group]
    sigmas = sorted({k[0] for k in mean if k[0] > 0})
    names = ("defended", "trusted-only", "oracle")
    lines = _header(
        [
            "seeds",
            "sigma_adv",
            *map(_variant, names),
            "defended - trusted-only",
            "defended: lowest seed",
        ]
    )
    for group in sets:
        for sigma in sigmas:
            cells = [_seed_range(group), f"{sigma:g}"]
            cells += [_over_set([mean[(sigma, n, k)] for k in group]) for n in names]
            diff = [mean[(sigma, "defended", k)] - mean[(sigma, "trusted-only", k)] for k in group]
            lo, hi = seed_interval(diff)
            cells.append(_signed({"mean": sum(diff) / len(diff), "ci95": [lo, hi]}))
            low = min(group, key=lambda k: mean[(sigma, "defended", k)])
            cells.append(f"{_fmt(mean[(sigma, 'defended', low)])} (seed {low})")
            lines.append(_row(cells))
    return lines


TABLES: dict[str, Table] = {
    t.name: t
    for t in (
        Table("tournament-leaderboard", (_TOURNAMENT,), _leaderboard),
        Table("tournament-curves", (_TOURNAMENT,), _curves),
        Table("tournament-memory", (_TOURNAMENT, _AGGREGATE), _memory),
        Table("figure3", (_FIGURE3,), _figure3),
        Table("sweep-headline", (_HEADLINE, _LOCALIZED), _sweep_headline),
        Table("partition-repair", (_LOCALIZED,), _partition_repair),
        Table("detection-whole", (_HEADLINE,), _detection_whole),
        Table("table1", (_HEADLINE, _HEADLINE_REPORT), _table1),
        Table("sweep-earlier", (_EARLIER,), _sweep_earlier),
        Table("sweep-paper", (_PAPER, _PAPER_REPORT), _sweep_paper),
        Table(
            "game-every-attack",
            (GAME, SELF_CHECK),
            lambda d: game_table(d.json(GAME), d.json(SELF_CHECK)),
        ),
        Table("game-moves", (MOVES,), lambda d: moves_table(d.json(MOVES))),
        Table(
            "every-attack",
            (EVERY_ATTACK, AS_WRITTEN),
            lambda d: every_attack_table(
                with_variant(
                    d.json(EVERY_ATTACK), d.json(AS_WRITTEN), "partition-rule", "as-written"
                )
            ),
        ),
        Table(
            "every-attack-margins",
            (EVERY_ATTACK,),
            lambda d: every_attack_margins(d.json(EVERY_ATTACK)),
        ),
        Table("guard-every-attack", (GUARD,), lambda d: every_attack_table(d.json(GUARD))),
        Table("guard-below-trusted", (GUARD,), lambda d: guard_table(d.json(GUARD))),
    )
}
"""Every generated table of the README by marker name, in the order the README shows them."""


def render(name: str, docs: Path | Docs) -> str:
    """The table ``name`` rendered from ``docs`` (a ``results/`` directory), without a final
    newline. A file it needs that is missing, or lacks a field: a one-line ValueError."""
    table = TABLES.get(name)
    if table is None:
        raise ValueError(f"unknown generated table {name!r}; known: {', '.join(TABLES)}")
    d = docs if isinstance(docs, Docs) else Docs(Path(docs))
    try:
        return "\n".join(table.build(d))
    except (KeyError, IndexError, TypeError, AttributeError, ZeroDivisionError) as exc:
        files = ", ".join(str(d.root / rel) for rel in table.sources)
        raise ValueError(
            f"README table {name!r}: cannot render it from {files}: {type(exc).__name__} {exc}"
        ) from None
