"""The sweep's tables over its points: detection, statistics over seeds, worst cases."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from components.evaluation import iqm, seed_interval
from harness.reporting.provenance import run_platform
from harness.sweep.config import SweepSettings
from harness.sweep.records import PointResult
from harness.sweep.results import (
    Detection,
    DetectionRow,
    OverSeedsRow,
    PairedRow,
    SweepResults,
    WorstPairedRow,
    WorstRow,
)

__all__ = [
    "PAIRS",
    "Cell",
    "SeedTables",
    "detection_table",
    "seed_tables",
    "sweep_results",
    "worst_tables",
]

PAIRS = (
    ("defended", "trusted-only"),
    ("defended", "no-defence"),
    ("robust", "trusted-only"),
    ("robust", "no-defence"),
    ("robust", "defended"),
    ("certified", "trusted-only"),
    ("certified", "no-defence"),
    ("partition-rule", "trusted-only"),
    ("partition-rule", "no-defence"),
    ("repair", "trusted-only"),
    ("repair", "no-defence"),
    ("repair", "defended"),
    ("guarded", "trusted-only"),
    ("guarded", "robust"),
    ("oracle", "defended"),
)
"""The paired comparisons the sweep reports (first minus second, seed by seed)."""


class Cell(NamedTuple):
    """A learner variant against an attack at one sigma (ordered as that tuple)."""

    attack: str
    sigma: float
    learner: str


class SeedTables(NamedTuple):
    """The statistics over seeds of :func:`seed_tables`."""

    over_seeds: list[OverSeedsRow]
    paired: list[PairedRow]
    worst_case: list[WorstRow]
    worst_paired: list[WorstPairedRow]


def sweep_results(
    config: SweepSettings,
    ordered: Sequence[PointResult],
    *,
    started: float,
    resumed_points: int | None,
    recorded_messages: int | None,
) -> SweepResults:
    """The results of the points ``ordered`` (in the order of the sweep's jobs), its wall
    time counted from ``started`` (:func:`time.perf_counter`) to when its tables are
    done."""
    points = tuple(row for r in ordered for row in r.rows())
    detection = tuple(detection_table(ordered))
    tables = seed_tables(ordered)
    return SweepResults(
        config=config,
        points=points,
        detection=detection,
        over_seeds=tuple(tables.over_seeds),
        paired=tuple(tables.paired),
        worst_case=tuple(tables.worst_case),
        worst_paired=tuple(tables.worst_paired),
        wall_seconds=round(time.perf_counter() - started, 1),
        platform=run_platform(),
        resumed_points=resumed_points,
        recorded_messages=recorded_messages,
    )


def detection_table(ordered: Sequence[PointResult]) -> list[DetectionRow]:
    """Per (attack, sigma, learner variant that decides): precision and recall of rejecting
    modified partitions and the repair rate (clean partitions of modified demonstrations
    kept), from the counts of all seeds summed."""
    parts: dict[Cell, list[Detection]] = {}
    for r in ordered:
        for res in r.results:
            if res.detection is not None:
                cell = Cell(r.key.attack, r.key.sigma, res.learner)
                parts.setdefault(cell, []).append(res.detection)
    return [
        DetectionRow(c.attack, c.sigma, c.learner, Detection.total(ds))
        for c, ds in sorted(parts.items())
    ]


def seed_tables(ordered: Sequence[PointResult]) -> SeedTables:
    """Statistics over seeds, a seed being one replicate (its own pool, trusted set, learner
    and evaluation episodes): per (attack, sigma, learner) the mean of the seed means with
    the 95% t-interval over seeds and the IQM; per (attack, sigma) and pair of
    :data:`PAIRS` the mean paired difference, seed by seed, with its t-interval."""
    means: dict[Cell, dict[int, float]] = {}
    for r in ordered:
        for res in r.results:
            cell = means.setdefault(Cell(r.key.attack, r.key.sigma, res.learner), {})
            cell[int(r.key.seed)] = float(res.stats.mean)
    over = []
    for c, by_seed in sorted(means.items()):
        v = [by_seed[s] for s in sorted(by_seed)]
        lo, hi = seed_interval(v)
        over.append(
            OverSeedsRow(
                attack=c.attack,
                sigma=c.sigma,
                learner=c.learner,
                seeds=tuple(sorted(by_seed)),
                seed_means=tuple(v),
                mean=float(np.mean(v)),
                ci95=(lo, hi),
                iqm=iqm(v),
            )
        )
    paired = []
    for attack, sigma in sorted({(c.attack, c.sigma) for c in means}):
        for a, b in PAIRS:
            x, y = means.get(Cell(attack, sigma, a)), means.get(Cell(attack, sigma, b))
            if not x or not y:
                continue
            both = sorted(set(x) & set(y))
            d = [x[s] - y[s] for s in both]
            lo, hi = seed_interval(d)
            paired.append(
                PairedRow(attack, sigma, a, b, tuple(both), tuple(d), float(np.mean(d)), (lo, hi))
            )
    worst, worst_paired = worst_tables(means)
    return SeedTables(over, paired, worst, worst_paired)


def worst_tables(
    means: Mapping[Cell, Mapping[int, float]],
) -> tuple[list[WorstRow], list[WorstPairedRow]]:
    """Each learner's worst case over the attacks it faced, per sigma > 0: per seed the
    lowest of its attack means (and which attack), then the mean and t-interval over seeds;
    and per pair of :data:`PAIRS` the paired difference of the two worst cases, seed by
    seed. Only (sigma, learner) cells that faced more than one attack."""
    by: dict[tuple[float, str], dict[str, Mapping[int, float]]] = {}
    for c, v in means.items():
        if c.sigma > 0:
            by.setdefault((c.sigma, c.learner), {})[c.attack] = v
    worst: dict[tuple[float, str], dict[int, tuple[float, str]]] = {}
    for key, per_attack in by.items():
        if len(per_attack) < 2:
            continue
        seeds = sorted(set.intersection(*(set(v) for v in per_attack.values())))
        worst[key] = {
            s: min((v[s], a) for a, v in sorted(per_attack.items())) for s in seeds
        }  # fmt: skip
    rows = []
    for (sigma, name), w in sorted(worst.items()):
        v = [w[s][0] for s in sorted(w)]
        lo, hi = seed_interval(v)
        rows.append(
            WorstRow(
                sigma=sigma,
                learner=name,
                seeds=tuple(sorted(w)),
                seed_worst=tuple(v),
                worst_attack=tuple(w[s][1] for s in sorted(w)),
                attacks=tuple(sorted(by[(sigma, name)])),
                mean=float(np.mean(v)),
                ci95=(lo, hi),
            )
        )
    paired = []
    for sigma in sorted({s for s, _ in worst}):
        for a, b in PAIRS:
            x, y = worst.get((sigma, a)), worst.get((sigma, b))
            if not x or not y:
                continue
            both = sorted(set(x) & set(y))
            d = [x[s][0] - y[s][0] for s in both]
            lo, hi = seed_interval(d)
            paired.append(
                WorstPairedRow(sigma, a, b, tuple(both), tuple(d), float(np.mean(d)), (lo, hi))
            )
    return rows, paired
