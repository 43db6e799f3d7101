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


def row_sweep(ctx: Context, full: bool = False) -> dict[str, Any]:
    small_kw = dict(ctx.sizes.sweep_small)
    full_cfg_kw: dict[str, Any] = dict(n_trajectories=PAPER_DEMOS, n_eval=100, workers=2)
    with tempfile.TemporaryDirectory(prefix="lfd-bench-sweep-") as tmp:
        small = SweepConfig(**{**full_cfg_kw, **small_kw, "out": str(Path(tmp) / "small")})
        small_fits, paper = (
            _sweep_fits(small),
            SweepConfig(**full_cfg_kw, out=str(Path(tmp) / "paper")),
        )
        paper_fits = _sweep_fits(paper)
        ctx.say(f"small sweep ({len(small_fits)} learner fits)")
        t0 = time.perf_counter()
        load0 = loadavg_1min()
        doc = run_sweep(small, progress=False)
        small_wall = time.perf_counter() - t0
        load1 = loadavg_1min()
        per_variant: dict[str, list[float]] = {}
        for p in doc["points"]:
            if float(p["seconds"]) > 0:  # trusted-only's repeats cost nothing
                per_variant.setdefault(p["learner"], []).append(float(p["seconds"]))
        c = {v: float(np.mean(x)) for v, x in per_variant.items()}
        missing = sorted(set(paper_fits) - set(c))
        if missing:
            raise ValueError(f"the small sweep has no point of learner(s) {missing}")
        w_small = sum(c[v] for v in small_fits)
        w_full = sum(c[v] for v in paper_fits)
        n_factor = paper.n_trajectories / small.n_trajectories
        estimate = small_wall * w_full / w_small * n_factor
        details = {
            "small_config": json_safe({**dataclasses.asdict(small), "out": "<tmp>/small"}),
            "paper_config": json_safe({**dataclasses.asdict(paper), "out": "<tmp>/paper"}),
            "small_wall_seconds": small_wall,
            "small_fits": len(small_fits),
            "paper_fits": len(paper_fits),
            "seconds_per_fit_by_learner": c,
            "W_small": w_small,
            "W_full": w_full,
            "trajectory_factor": n_factor,
            "estimate_seconds": estimate,
            "loadavg_small": [load0, load1],
        }
        formula = (
            "T_paper ~ T_small x (W_paper / W_small)"
            + (" x (n_paper / n_small)" if n_factor != 1 else "")
            + f" = {small_wall:.0f} s x ({w_full:.0f} / {w_small:.0f})"
            + (f" x {n_factor:g}" if n_factor != 1 else "")
            + f" = {estimate / 60:.1f} min, where W sums over a sweep's learner fits "
            f"the mean measured seconds (train + evaluate {small.n_eval} episodes, inside the actors) "
            f"of that learner variant in the small sweep ({', '.join(f'{v} {x:.1f} s' for v, x in c.items())}); "
            f"{len(small_fits)} fits measured, {len(paper_fits)} in the paper-scale sweep "
            "(trusted-only once per seed); both with 2 learner actors"
        )
        if not full:
            return make_row(
                "8",
                what=(
                    "paper-scale sweep (1000 trajectories, 6 sigmas, 4 learner variants, "
                    "3 seeds, 100 evaluation episodes) - EXTRAPOLATED"
                ),
                measured=estimate / 60,
                baseline=small_wall / 60,
                unit="min",
                measured_label="EXTRAPOLATION of the paper-scale sweep's wall time",
                baseline_label=f"measured wall time of the small sweep ({len(small_fits)} fits)",
                checks=[Check("minutes (extrapolated)", estimate / 60, "<=", 30)],
                timed=(
                    "wall time of run_sweep (starting the actors, data generation, the "
                    f"attacks, training, evaluation, report and recording) of the small sweep "
                    f"({small.n_trajectories} trajectories, seeds {list(small.seeds)}, sigmas "
                    f"{list(small.sigmas)}, the 4 learner variants, the 4 cost attacks, 100 "
                    "evaluation episodes); --full-sweep runs the real one"
                ),
                details=details,
                notes=[
                    formula,
                    "the small sweep's fixed costs (starting the actors, a seed's "
                    "pool and reward model) are scaled with the fits, so the estimate leans high",
                ]
                + (
                    []
                    if n_factor == 1
                    else [
                        f"the small sweep uses {small.n_trajectories} "
                        "trajectories per point, the paper scale "
                        f"{paper.n_trajectories}: scaled linearly"
                    ]
                ),
            )
        ctx.say("paper-scale sweep (long)")
        t0 = time.perf_counter()
        run_sweep(paper, progress=False)
        real = time.perf_counter() - t0
        details["paper_wall_seconds"] = real
        return make_row(
            "8",
            what=(
                "paper-scale sweep (1000 trajectories, 6 sigmas, 4 learner variants, "
                "3 seeds, 100 evaluation episodes, and the 4 cost attacks), RUN"
            ),
            measured=real / 60,
            baseline=estimate / 60,
            unit="min",
            measured_label="measured wall time of the paper-scale sweep",
            baseline_label="its extrapolation from the small sweep",
            checks=[Check("minutes", real / 60, "<=", 30)],
            timed="wall time of run_sweep at paper scale, everything included (recording too)",
            details=details,
            notes=[formula],
        )
