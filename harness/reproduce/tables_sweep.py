"""The generated tables of the one-shot sweeps: the headline, Table 1 beside the paper's, the
paper-scale sweep, detection and the earlier confirmation sets (``results/sweep*``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

from components.evaluation import seed_interval
from harness.reporting.formatting import MeanCI
from harness.reporting.formatting import fmt as _fmt
from harness.reporting.formatting import interval as _interval
from harness.reproduce.markdown import Docs, header, ratio, signed, table_row, variant
from harness.seeds import CONFIRMATION_SEEDS
from harness.sweep import config as sweep_config
from harness.sweep.paper import PAPER_TABLE1
from harness.sweep.results import OverSeedsRow, PairedRow, PointRow, SweepResults

HEADLINE = "sweep-headline/sweep.json"
HEADLINE_REPORT = "sweep-headline/report.md"
LOCALIZED = "sweep-localized-headline/sweep.json"
EARLIER = "sweep-earlier-seeds/sweep.json"
PAPER = "sweep-paper/sweep.json"
PAPER_REPORT = "sweep-paper/report.md"


def sweep_at(d: Docs, rel: str) -> SweepResults:
    """The sweep of ``results/REL`` (a one-line ValueError naming it when it is not one)."""
    return SweepResults.from_json(d.json(rel), d.root / rel)


def _over(doc: SweepResults) -> dict[tuple[float, str], OverSeedsRow]:
    """(sigma, learner) -> the learner variant over seeds, for the sweep's main attack."""
    attack = doc.config.attack
    return {(r.sigma, r.learner): r for r in doc.over_seeds if r.attack == attack}


def _paired(doc: SweepResults) -> dict[tuple[float, str, str], PairedRow]:
    attack = doc.config.attack
    return {(r.sigma, r.a, r.b): r for r in doc.paired if r.attack == attack}


def _variants(docs: Sequence[SweepResults]) -> list[str]:
    """The learner variants the sweeps hold, in the order of :data:`harness.sweep.config.LEARNERS`
    (read when called), then any other in the order the JSON first names it."""
    present = list(dict.fromkeys(name for doc in docs for (_, name) in _over(doc)))
    known = [n for n in sweep_config.LEARNERS if n in present]
    return known + [n for n in present if n not in known]


def _variant_cells(
    over: dict[tuple[float, str], OverSeedsRow],
    sigma: float,
    names: Sequence[str],
    first: dict[str, str],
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
            cell = _fmt(r.mean)
        cells.append(cell)
    return cells


_HEADLINE_ROWS: tuple[tuple[str, float], ...] = (
    (HEADLINE, 0.0),
    (HEADLINE, 0.54),
    (HEADLINE, 0.81),
    (LOCALIZED, 0.54),
    (LOCALIZED, 0.81),
)
_HEADLINE_PAIRS = (
    ("defended", "trusted-only"),
    ("defended", "no-defence"),
    ("repair", "trusted-only"),
)
"""The paired differences the headline table shows (those the JSON holds)."""
_FORM = {"trajectory": "whole trajectory", "partition": "localized"}


def sweep_headline(d: Docs) -> list[str]:
    """The 10-seed headline: a column per learner variant in the sweeps, then the paired
    differences, for the clean row and sigma 0.54 / 0.81 of both attack forms."""
    docs = {rel: sweep_at(d, rel) for rel, _ in _HEADLINE_ROWS}
    names = _variants(list(docs.values()))
    held = {key[1:] for doc in docs.values() for key in _paired(doc)}
    pairs = [p for p in _HEADLINE_PAIRS if p in held]
    lines = header(
        [
            "sigma_adv",
            "attack form",
            *(variant(n) for n in names),
            *(f"{variant(a)} - {variant(b)}" for a, b in pairs),
        ]
    )
    first: dict[str, str] = {}
    for rel, sigma in _HEADLINE_ROWS:
        doc = docs[rel]
        locality = doc.config.locality
        form = "(clean)" if sigma == 0 else _FORM.get(locality, locality)
        paired = _paired(doc)
        cells = [f"{sigma:g}", form, *_variant_cells(_over(doc), sigma, names, first)]
        for a, b in pairs:
            r = paired.get((sigma, a, b))
            cells.append("—" if r is None else signed(r))
        lines.append(table_row(cells))
    return lines


@dataclasses.dataclass(frozen=True)
class _Pooled:
    mean: float
    std: float
    max: float
    min: float


def _pooled(doc: SweepResults, learner: str) -> dict[float, _Pooled]:
    """sigma -> Table 1's statistics over the pooled episodes of all seeds, from the points'
    per-seed statistics (population std, as the paper's). The median and the bootstrap
    interval of the pooled episodes cannot be had from these: see :func:`_report_table1`."""
    attack = doc.config.attack
    points: dict[float, list[PointRow]] = {}
    for p in doc.points:
        if p.attack == attack and p.learner == learner:
            points.setdefault(p.sigma, []).append(p)
    out = {}
    for sigma, ps in points.items():
        n = sum(p.episodes for p in ps)
        mean = sum(p.episodes * p.mean for p in ps) / n
        var = sum(p.episodes * (p.std**2 + (p.mean - mean) ** 2) for p in ps) / n
        out[sigma] = _Pooled(
            mean, math.sqrt(max(var, 0.0)), max(p.max for p in ps), min(p.min for p in ps)
        )
    return out


def _report_table1(
    d: Docs, rel: str, doc: SweepResults, sigmas: Iterable[float]
) -> dict[str, dict[str, str]]:
    """Table 1 of the sweep's ``report.md``: row label -> column -> cell. The median and the
    bootstrap interval of the pooled episodes are written there only (``sweep.json`` keeps
    per-seed statistics, not the episodes). The report must be of the run of ``doc``: the
    same seeds and wall time."""
    path, text = d.root / rel, d.text(rel)
    run = (f"seeds {list(doc.config.seeds)}.", f"Wall time {doc.wall_seconds} s")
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


def table1(d: Docs) -> list[str]:
    """Table 1, no defence, beside the paper's: the whole-trajectory 10-seed run's episodes
    of all seeds pooled (median and interval: from its report, see :func:`_report_table1`)."""
    doc = sweep_at(d, HEADLINE)
    pooled = _pooled(doc, "no-defence")
    report = _report_table1(d, HEADLINE_REPORT, doc, pooled)
    head = ("sigma_adv", "average", "std", "median", "max", "min", "95% CI")
    lines = header([*head, "paper average", "paper median"])
    for sigma in sorted(pooled):
        st, label = pooled[sigma], _t1_label(sigma)
        shown = report[label]
        cells = [label, _fmt(st.mean), _fmt(st.std), shown["median"], _fmt(st.max), _fmt(st.min)]
        lines.append(table_row([*cells, shown["95% CI"], _paper(sigma, 0), _paper(sigma, 2)]))
    return lines


_PAPER_SCALE_VARIANTS = ("defended", "partition-rule", "trusted-only", "oracle")
"""The paper-scale table's learner columns (any other variant the sweep holds follows)."""


def sweep_paper(d: Docs) -> list[str]:
    """The paper-scale sweep: no defence pooled as Table 1 (interval from its report), the
    paper's average, and the learner variants over seeds."""
    doc = sweep_at(d, PAPER)
    pooled = _pooled(doc, "no-defence")
    report = _report_table1(d, PAPER_REPORT, doc, pooled)
    over = _over(doc)
    present = _variants([doc])
    names = [n for n in _PAPER_SCALE_VARIANTS if n in present]
    names += [n for n in present if n not in names and n != "no-defence"]
    lines = header(
        ["sigma_adv", f"{variant('no-defence')} (ours, pooled)", "paper", *map(variant, names)]
    )
    first: dict[str, str] = {}
    for sigma in sorted(pooled):
        label = _t1_label(sigma)
        cells = [label, f"{_fmt(pooled[sigma].mean)} {report[label]['95% CI']}", _paper(sigma, 0)]
        lines.append(table_row(cells + _variant_cells(over, sigma, names, first)))
    return lines


_REPAIR_ROWS = ("partition-rule", "defended", "repair", "oracle")
"""The partition-repair table's rows (any other variant with detection counts follows)."""


def _detection(d: Docs, rel: str, label: str, keys: tuple[str, ...]) -> list[str]:
    """``keys`` (e.g. repair / recall / precision) of the modified partitions of the sweep
    ``rel``, per variant with detection counts and sigma > 0."""
    doc = sweep_at(d, rel)
    attack = doc.config.attack
    rows = {(r.learner, r.sigma): r for r in doc.detection if r.attack == attack}
    sigmas = sorted({s for _, s in rows if s > 0})
    present = list(dict.fromkeys(name for name, _ in rows))
    names = [n for n in _REPAIR_ROWS if n in present]
    names += [n for n in sweep_config.LEARNERS if n in present and n not in names]
    names += [n for n in present if n not in names]
    lines = header([f"{label}, sigma_adv", *(f"{s:g}" for s in sigmas)])
    for name in names:
        row_label = name if name == "oracle" else f"{name}: {' / '.join(keys)}"
        cells = [row_label]
        for s in sigmas:
            r = rows.get((name, s))
            cells.append(
                "—" if r is None else " / ".join(ratio(getattr(r.detection, k)) for k in keys)
            )
        lines.append(table_row(cells))
    return lines


def partition_repair(d: Docs) -> list[str]:
    """Repair / recall / precision of the localized attack's modified partitions, per sigma."""
    return _detection(d, LOCALIZED, "localized", ("repair", "recall", "precision"))


def detection_whole(d: Docs) -> list[str]:
    """Recall / precision against the whole-trajectory attack, per sigma."""
    return _detection(d, HEADLINE, "whole trajectory", ("recall", "precision"))


_EARLIER_SETS = ("sweep", "sweep-pooled-all", "sweep-pooled")
"""The earlier confirmation sets (harness.seeds.CONFIRMATION_SEEDS) the earlier-seeds table
groups its seeds by, in this order."""


def _seed_range(seeds: Sequence[int]) -> str:
    s = sorted(seeds)
    return f"{s[0]}-{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else ",".join(map(str, s))


def _over_set(values: Sequence[float]) -> str:
    lo, hi = seed_interval(values)
    return _interval(MeanCI(sum(values) / len(values), (lo, hi)))


def sweep_earlier(d: Docs) -> list[str]:
    """The headline learner on the earlier confirmation sets, one row per set and sigma > 0:
    defended, trusted-only and the oracle over the set's seeds, the paired defended -
    trusted-only, and the lowest seed of defended (from the points of every seed)."""
    doc = sweep_at(d, EARLIER)
    attack = doc.config.attack
    mean = {(p.sigma, p.learner, p.seed): p.mean for p in doc.points if p.attack == attack}
    run_seeds = list(doc.config.seeds)
    sets = [[s for s in run_seeds if s in CONFIRMATION_SEEDS[name]] for name in _EARLIER_SETS]
    sets = [group for group in sets if group]
    sigmas = sorted({k[0] for k in mean if k[0] > 0})
    names = ("defended", "trusted-only", "oracle")
    lines = header(
        [
            "seeds",
            "sigma_adv",
            *map(variant, names),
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
            cells.append(signed(MeanCI(sum(diff) / len(diff), (lo, hi))))
            low = min(group, key=lambda k: mean[(sigma, "defended", k)])
            cells.append(f"{_fmt(mean[(sigma, 'defended', low)])} (seed {low})")
            lines.append(table_row(cells))
    return lines
