"""The driver of ``lfd-arena bench``: runs the selected rows and writes BENCHMARKS.md,
benchmarks.json and learner_scaling.png."""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from harness.bench.context import Context
from harness.bench.fit import row_defended_fit
from harness.bench.frechet import row_frechet, row_learner_round, run_scaling
from harness.bench.measure import json_safe, loadavg_1min, machine_info
from harness.bench.render import markdown, plot_scaling
from harness.bench.rollouts import row_generation, row_policy_eval
from harness.bench.rows import ROWS, empty_row, parse_rows
from harness.bench.sizes import Sizes
from harness.bench.sweep import row_sweep
from harness.bench.tournament import (
    row_current_default,
    row_memory,
    row_recording,
    row_tournament_cpus,
)
from harness.outputs import prepare_out_dir
from recordings import write_atomic

__all__ = ["OUTPUT_FILES", "run_bench"]

OUTPUT_FILES = ("BENCHMARKS.md", "benchmarks.json", "learner_scaling.png")


def run_bench(
    rows: str | Sequence[str] | None = None,
    *,
    fast: bool = False,
    out: str | Path | None = ".",
    overwrite: bool = False,
    full_sweep: bool = False,
    full_memory: bool = False,
    progress: bool = True,
    sizes: Sizes | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Run the selected rows and write ``out/{BENCHMARKS.md, benchmarks.json,
    learner_scaling.png}`` (atomically; ``out=None`` writes nothing). Returns the document."""
    ids = parse_rows(rows)
    out_dir = (
        prepare_out_dir(
            Path(out), marker=OUTPUT_FILES, overwrite=overwrite, what="benchmark results"
        )
        if out is not None
        else None
    )
    sizes = sizes or (Sizes.fast() if fast else Sizes.default())
    t_start = time.perf_counter()
    load_start = [round(x, 2) for x in os.getloadavg()]
    bar = tqdm(
        total=len(ids),
        desc="bench",
        unit="row",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )

    def say(msg: str) -> None:
        bar.set_postfix_str(msg[:70], refresh=True)

    ctx = Context(sizes, say)
    runners = _runners(ctx, full_memory=full_memory, full_sweep=full_sweep)
    try:
        results, scaling = _run_rows(ids, runners, ctx, bar, skip_sweep=fast and not full_sweep)
    finally:
        bar.close()
    doc: dict[str, Any] = {
        "schema": 1,
        "mode": "fast" if fast else "default",
        "command": command
        or "harness.bench.run.run_bench("
        + ", ".join([f"rows={ids!r}", f"fast={fast}"] + (["full_sweep=True"] if full_sweep else []))
        + ")",
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "machine": machine_info(),
        "loadavg_start": load_start,
        "loadavg_end": [round(x, 2) for x in os.getloadavg()],
        "sizes": dataclasses.asdict(sizes),
        "rows": results,
        "wall_seconds": time.perf_counter() - t_start,
    }
    if scaling is not None:
        doc["scaling"] = scaling
    doc = json_safe(doc)
    if out_dir is not None:
        _write(out_dir, doc, with_plot=bool(scaling) and "error" not in scaling)
    return doc


def _runners(
    ctx: Context, *, full_memory: bool, full_sweep: bool
) -> dict[str, Callable[[], dict[str, Any]]]:
    """Row id -> the function that measures it (every row but ``scaling``)."""
    return {
        "1": lambda: row_frechet(ctx),
        "2": lambda: row_learner_round(ctx),
        "3": lambda: row_policy_eval(ctx),
        "4": lambda: row_generation(ctx),
        "5": lambda: row_tournament_cpus(ctx),
        "6": lambda: row_recording(ctx),
        "7": lambda: row_memory(ctx, full=full_memory),
        "8": lambda: row_sweep(ctx, full=full_sweep),
        "9": lambda: row_defended_fit(ctx),
        "10": lambda: row_current_default(ctx),
    }


def _run_rows(
    ids: Sequence[str],
    runners: dict[str, Callable[[], dict[str, Any]]],
    ctx: Context,
    bar: tqdm,
    *,
    skip_sweep: bool,
) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """The rows ``ids`` measured in order (a row that raises is an error row), each with
    its seconds and load averages, and the scaling section if ``scaling`` is among them."""
    results: list[dict[str, Any]] = []
    scaling: dict[str, Any] | None = None
    for rid in ids:
        bar.set_description(f"bench {rid} {ROWS[rid]}")
        l0, t0 = loadavg_1min(), time.perf_counter()
        if rid == "scaling":
            try:
                scaling = run_scaling(ctx)
            except Exception as exc:
                scaling = {"error": f"{type(exc).__name__}: {exc}"}
            bar.update()
            continue
        if rid == "8" and skip_sweep:
            row = empty_row(
                rid,
                "skipped",
                "skipped in fast mode: the default mode "
                "estimates the paper-scale sweep, --full-sweep runs it",
            )
        else:
            try:
                row = runners[rid]()
            except Exception as exc:
                row = empty_row(rid, "error", f"{type(exc).__name__}: {exc}")
        row["seconds"] = time.perf_counter() - t0
        row["loadavg"] = [l0, loadavg_1min()]
        results.append(row)
        bar.update()
    return results, scaling


def _write(out_dir: Path, doc: dict[str, Any], *, with_plot: bool) -> None:
    """The plot (if any), benchmarks.json and BENCHMARKS.md of ``doc``, each atomically."""
    if with_plot:
        write_atomic(out_dir / "learner_scaling.png", plot_scaling(doc["scaling"]))
    write_atomic(out_dir / "benchmarks.json", json.dumps(doc, indent=2) + "\n")
    write_atomic(out_dir / "BENCHMARKS.md", markdown(doc, with_plot))
