"""The README's tables of the every-attack sweeps (``results/sweep-every-attack``,
``results/sweep-guard``): every learner against every attack with its worst case, the margins
the robustness claims rest on, and how often each defence fell below T_C alone. Registered
in :data:`harness.reproduce.tables.TABLES`."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from harness.reporting.formatting import fmt as _fmt
from harness.sweep.results import SweepResults, WorstPairedRow

__all__ = [
    "AS_WRITTEN",
    "EVERY_ATTACK",
    "GUARD",
    "every_attack_margins",
    "every_attack_table",
    "guard_table",
    "sweep_of",
    "with_variant",
]

EVERY_ATTACK = "sweep-every-attack/sweep.json"
"""The run both tables are read from."""
AS_WRITTEN = "sweep-every-attack-as-written/sweep.json"
"""Algorithm 1 as written on the every-attack run's seeds (a column of its table)."""
GUARD = "sweep-guard/sweep.json"
"""The held-out guard's run (its tables: :func:`every_attack_table`, :func:`guard_table`)."""

COLUMNS = (
    ("no-defence", "no defence"),
    ("trusted-only", "trusted-only"),
    ("partition-rule", "Algorithm 1 (partition rule)"),
    ("as-written", "Algorithm 1 as written (T_C start)"),
    ("certified", "certified (k = 10)"),
    ("defended", "defended (previous default)"),
    ("robust", "robust (defended + transition check)"),
    ("guarded", "guarded (robust + held-out guard)"),
    ("oracle", "oracle"),
)
"""The learner variants of the table, in order, with their headings."""

STEALTHY = ("adaptive-gradient", "mimicry", "adaptive-state", "low-intensity")
"""The attacks that know the defence."""

Doc = dict[str, Any]
"""A ``sweep.json`` document as read."""

_Row = TypeVar("_Row")


def sweep_of(doc: Doc | SweepResults) -> SweepResults:
    """The results of a ``sweep.json`` document (a one-line ValueError when it is not
    one), or ``doc`` itself when it is read already."""
    return doc if isinstance(doc, SweepResults) else SweepResults.from_json(doc)


def _table(rows: tuple[_Row, ...] | None, name: str) -> tuple[_Row, ...]:
    """The table ``name`` of a sweep; a sweep written before it existed has none (a
    missing key of its document)."""
    if rows is None:
        raise KeyError(name)
    return rows


def with_variant(
    doc: Doc | SweepResults, other: Doc | SweepResults, name: str, label: str
) -> SweepResults:
    """``doc`` with ``other``'s rows of learner ``name`` added as learner ``label`` (its
    means over seeds and worst cases: a variant another run evaluated on the same seeds)."""
    base, more = sweep_of(doc), sweep_of(other)
    over = [dataclasses.replace(r, learner=label) for r in more.over_seeds if r.learner == name]
    worst = [
        dataclasses.replace(r, learner=label) for r in more.worst_case or () if r.learner == name
    ]
    return dataclasses.replace(
        base,
        over_seeds=(*base.over_seeds, *over),
        worst_case=(*(base.worst_case or ()), *worst),
    )


def _cell(row: Any, signed: bool = False) -> str:
    """``mean [lo, hi]`` of a row with a mean and its interval (``—``: no row)."""
    if row is None:
        return "—"
    lo, hi = row.ci95
    f: Callable[[float], str] = (lambda v: f"{v:+.1f}") if signed else _fmt
    return f"{f(row.mean)} [{_fmt(lo)}, {_fmt(hi)}]"


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def every_attack_table(doc: Doc | SweepResults) -> list[str]:
    """Per sigma > 0 and attack, each variant's mean over seeds with its interval; then its
    worst case over attacks (per seed the lowest attack, then over seeds)."""
    res = sweep_of(doc)
    over = {(r.attack, r.sigma, r.learner): r for r in res.over_seeds}
    worst = {(r.sigma, r.learner): r for r in _table(res.worst_case, "worst_case")}
    names = [(k, h) for k, h in COLUMNS if any(n == k for _, _, n in over)]
    attacks = sorted({a for a, s, _ in over if s > 0}, key=lambda a: (a in STEALTHY, a))
    lines = [_row(["sigma_adv", "attack", *(h for _, h in names)])]
    lines.append("|---|---|" + "---|" * len(names))
    clean = {n: r for (_, s, n), r in over.items() if s == 0}
    if clean:
        lines.append(_row(["0", "(clean)", *(_cell(clean.get(k)) for k, _ in names)]))
    for sigma in sorted({s for s, _ in worst}):
        for a in attacks:
            label = f"{a} (knows the defence)" if a in STEALTHY else a
            cells = [_cell(over.get((a, sigma, k))) for k, _ in names]
            lines.append(_row([f"{sigma:g}", label, *cells]))
        cells = [f"**{_cell(worst.get((sigma, k)))}**" for k, _ in names]
        lines.append(_row([f"{sigma:g}", "**worst case over attacks**", *cells]))
    return lines


def _worst_paired(res: SweepResults) -> dict[tuple[float, str, str], WorstPairedRow]:
    return {(r.sigma, r.a, r.b): r for r in _table(res.worst_paired, "worst_paired")}


def every_attack_margins(doc: Doc | SweepResults) -> list[str]:
    """Per sigma: robust's worst case against trusted-only's and no defence's
    (paired by seed); against each attack that knows the defence, robust minus no defence
    (paired) and the share of the modified demonstrations the default filter (``robust``)
    let in: ``defended``, the previous default, rejects only what robust rejects, so it
    lets in at least as many."""
    res = sweep_of(doc)
    worst = _worst_paired(res)
    paired = {(r.attack, r.sigma, r.a, r.b): r for r in res.paired}
    det = {(r.attack, r.sigma, r.learner): r.detection for r in res.detection}
    sigmas = sorted({s for s, _, _ in worst})
    lines = [_row(["comparison (paired by seed)", *(f"sigma {s:g}" for s in sigmas)])]
    lines.append("|---|" + "---|" * len(sigmas))
    for a, b in (("robust", "trusted-only"), ("robust", "no-defence"), ("robust", "defended")):
        cells = [_cell(worst.get((s, a, b)), signed=True) for s in sigmas]
        if any(c != "—" for c in cells):
            lines.append(_row([f"worst case: {a} − {b}", *cells]))
    for attack in STEALTHY:
        cells = [
            _cell(paired.get((attack, s, "robust", "no-defence")), signed=True) for s in sigmas
        ]
        lines.append(_row([f"{attack}: robust − no defence", *cells]))
    for attack in STEALTHY:
        cells = []
        for s in sigmas:
            r = det.get((attack, s, "robust"))
            if r is None or not r.modified_demos or r.modified_demos_accepted is None:
                cells.append("—")
                continue
            n, k = r.modified_demos, r.modified_demos_accepted
            cells.append(f"{k / n:.0%} of {n}")
        lines.append(_row([f"{attack}: modified demonstrations robust lets in", *cells]))
    return lines


def guard_table(doc: Doc | SweepResults) -> list[str]:
    """Per sigma: for ``robust`` and ``guarded``, the points (seed x attack) below T_C alone
    and the largest shortfall, the worst case minus trusted-only's (paired by seed), and
    how often the guard fell back (its result T_C's where robust's was not)."""
    res = sweep_of(doc)
    mean = {(p.seed, p.sigma, p.attack, p.learner): p.mean for p in res.points}
    worst = _worst_paired(res)
    sigmas = sorted({k[1] for k in mean})
    lines = [_row(["per point (seed x attack)", *(f"sigma {s:g}" for s in sigmas)])]
    lines.append("|---|" + "---|" * len(sigmas))
    for name in ("robust", "guarded"):
        cells = []
        for s in sigmas:
            gaps = [
                mean[(seed, sig, a, name)] - mean[(seed, sig, a, "trusted-only")]
                for (seed, sig, a, n) in mean
                if n == name and sig == s
            ]
            below = [g for g in gaps if g < 0]
            low = f", at worst {min(below):+.1f}" if below else ""
            cells.append(f"{len(below)} of {len(gaps)}{low}")
        lines.append(_row([f"{name}: points below trusted-only", *cells]))
    cells = []
    for s in sigmas:
        keys = [k for k in mean if k[3] == "guarded" and k[1] == s]
        back = sum(
            1
            for seed, sig, a, _ in keys
            if mean[(seed, sig, a, "guarded")] == mean[(seed, sig, a, "trusted-only")]
            and mean[(seed, sig, a, "robust")] != mean[(seed, sig, a, "trusted-only")]
        )
        cells.append(f"{back} of {len(keys)}")
    lines.append(_row(["guarded fell back to T_C alone", *cells]))
    for a, b in (("guarded", "trusted-only"), ("robust", "trusted-only"), ("guarded", "robust")):
        cells = [_cell(worst.get((s, a, b)), signed=True) for s in sigmas]
        if any(c != "—" for c in cells):
            lines.append(_row([f"worst case over attacks: {a} − {b}", *cells]))
    return lines
