"""Row 8: the paper-scale sweep's wall time, extrapolated from a smaller sweep (or run)."""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from harness.bench.context import Context
from harness.bench.measure import json_safe, loadavg_1min
from harness.bench.rows import Check, make_row
from harness.bench.sizes import PAPER_DEMOS
from harness.sweep.run import SweepConfig, learner_fits, point_jobs, run_sweep

__all__ = ["row_sweep"]


def _sweep_fits(cfg) -> list[str]:
    """The learner fits a sweep runs (its actors train trusted-only once per seed)."""
    return [name for _, name in learner_fits(point_jobs(cfg))]


@dataclasses.dataclass(frozen=True)
class _Extrapolation:
    """The small sweep as measured and the paper-scale sweep's wall time estimated from it."""

    small: SweepConfig
    paper: SweepConfig
    small_fits: list[str]
    paper_fits: list[str]
    small_wall: float
    loads: list[float]
    per_fit: dict[str, float]
    """Learner variant -> its mean seconds per fit in the small sweep."""
    w_small: float
    w_full: float
    n_factor: float
    estimate: float

    def details(self) -> dict[str, Any]:
        return {
            "small_config": json_safe({**dataclasses.asdict(self.small), "out": "<tmp>/small"}),
            "paper_config": json_safe({**dataclasses.asdict(self.paper), "out": "<tmp>/paper"}),
            "small_wall_seconds": self.small_wall,
            "small_fits": len(self.small_fits),
            "paper_fits": len(self.paper_fits),
            "seconds_per_fit_by_learner": self.per_fit,
            "W_small": self.w_small,
            "W_full": self.w_full,
            "trajectory_factor": self.n_factor,
            "estimate_seconds": self.estimate,
            "loadavg_small": self.loads,
        }

    def formula(self) -> str:
        n_factor, c = self.n_factor, self.per_fit
        return (
            "T_paper ~ T_small x (W_paper / W_small)"
            + (" x (n_paper / n_small)" if n_factor != 1 else "")
            + f" = {self.small_wall:.0f} s x ({self.w_full:.0f} / {self.w_small:.0f})"
            + (f" x {n_factor:g}" if n_factor != 1 else "")
            + f" = {self.estimate / 60:.1f} min, where W sums over a sweep's learner fits "
            f"the mean measured seconds (train + evaluate {self.small.n_eval} episodes, inside the actors) "
            f"of that learner variant in the small sweep ({', '.join(f'{v} {x:.1f} s' for v, x in c.items())}); "
            f"{len(self.small_fits)} fits measured, {len(self.paper_fits)} in the paper-scale sweep "
            "(trusted-only once per seed); both with 2 learner actors"
        )


def _extrapolate(ctx: Context, small: SweepConfig, paper: SweepConfig) -> _Extrapolation:
    """Run the small sweep and scale its wall time by the paper-scale sweep's learner fits,
    each weighted by its variant's measured seconds per fit."""
    small_fits = _sweep_fits(small)
    paper_fits = _sweep_fits(paper)
    ctx.say(f"small sweep ({len(small_fits)} learner fits)")
    t0 = time.perf_counter()
    load0 = loadavg_1min()
    doc = run_sweep(small, progress=False)
    small_wall = time.perf_counter() - t0
    load1 = loadavg_1min()
    per_variant: dict[str, list[float]] = {}
    for p in doc.points:
        if float(p.seconds) > 0:  # trusted-only's repeats cost nothing
            per_variant.setdefault(p.learner, []).append(float(p.seconds))
    c = {v: float(np.mean(x)) for v, x in per_variant.items()}
    missing = sorted(set(paper_fits) - set(c))
    if missing:
        raise ValueError(f"the small sweep has no point of learner(s) {missing}")
    w_small = sum(c[v] for v in small_fits)
    w_full = sum(c[v] for v in paper_fits)
    n_factor = paper.n_trajectories / small.n_trajectories
    estimate = small_wall * w_full / w_small * n_factor
    return _Extrapolation(
        small,
        paper,
        small_fits,
        paper_fits,
        small_wall,
        [load0, load1],
        c,
        w_small,
        w_full,
        n_factor,
        estimate,
    )


def _extrapolated_row(ex: _Extrapolation) -> dict[str, Any]:
    small = ex.small
    return make_row(
        "8",
        what=(
            "paper-scale sweep (1000 trajectories, 6 sigmas, 4 learner variants, "
            "3 seeds, 100 evaluation episodes) - EXTRAPOLATED"
        ),
        measured=ex.estimate / 60,
        baseline=ex.small_wall / 60,
        unit="min",
        measured_label="EXTRAPOLATION of the paper-scale sweep's wall time",
        baseline_label=f"measured wall time of the small sweep ({len(ex.small_fits)} fits)",
        checks=[Check("minutes (extrapolated)", ex.estimate / 60, "<=", 30)],
        timed=(
            "wall time of run_sweep (starting the actors, data generation, the "
            f"attacks, training, evaluation, report and recording) of the small sweep "
            f"({small.n_trajectories} trajectories, seeds {list(small.seeds)}, sigmas "
            f"{list(small.sigmas)}, the 4 learner variants, the 4 cost attacks, 100 "
            "evaluation episodes); --full-sweep runs the real one"
        ),
        details=ex.details(),
        notes=[
            ex.formula(),
            "the small sweep's fixed costs (starting the actors, a seed's "
            "pool and reward model) are scaled with the fits, so the estimate leans high",
        ]
        + (
            []
            if ex.n_factor == 1
            else [
                f"the small sweep uses {small.n_trajectories} "
                "trajectories per point, the paper scale "
                f"{ex.paper.n_trajectories}: scaled linearly"
            ]
        ),
    )


def _full_row(ctx: Context, ex: _Extrapolation) -> dict[str, Any]:
    """Run the paper-scale sweep itself: its wall time against the extrapolation."""
    ctx.say("paper-scale sweep (long)")
    t0 = time.perf_counter()
    run_sweep(ex.paper, progress=False)
    real = time.perf_counter() - t0
    details = ex.details()
    details["paper_wall_seconds"] = real
    return make_row(
        "8",
        what=(
            "paper-scale sweep (1000 trajectories, 6 sigmas, 4 learner variants, "
            "3 seeds, 100 evaluation episodes, and the 4 cost attacks), RUN"
        ),
        measured=real / 60,
        baseline=ex.estimate / 60,
        unit="min",
        measured_label="measured wall time of the paper-scale sweep",
        baseline_label="its extrapolation from the small sweep",
        checks=[Check("minutes", real / 60, "<=", 30)],
        timed="wall time of run_sweep at paper scale, everything included (recording too)",
        details=details,
        notes=[ex.formula()],
    )


def row_sweep(ctx: Context, full: bool = False) -> dict[str, Any]:
    small_kw = dict(ctx.sizes.sweep_small)
    full_cfg_kw: dict[str, Any] = dict(n_trajectories=PAPER_DEMOS, n_eval=100, workers=2)
    with tempfile.TemporaryDirectory(prefix="lfd-bench-sweep-") as tmp:
        small = SweepConfig(**{**full_cfg_kw, **small_kw, "out": str(Path(tmp) / "small")})
        paper = SweepConfig(**full_cfg_kw, out=str(Path(tmp) / "paper"))
        ex = _extrapolate(ctx, small, paper)
        return _full_row(ctx, ex) if full else _extrapolated_row(ex)
