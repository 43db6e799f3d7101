"""``lfd-arena bench``: every performance target measured beside its baseline (:mod:`harness.bench`)."""

from __future__ import annotations

import argparse
import os
import shlex
from pathlib import Path

from harness.bench import ROWS, console_table, parse_rows
from harness.cli.loopback import loopback_only

__all__ = ["register"]


def run(args: argparse.Namespace) -> int:
    loopback_only()
    from harness.bench.run import run_bench  # imports ray, torch: after loopback_only

    command = "lfd-arena bench" + "".join(f" {shlex.quote(a)}" for a in _argv_of(args))
    doc = run_bench(
        args.only,
        fast=args.fast,
        out=args.out,
        overwrite=args.overwrite,
        full_sweep=args.full_sweep,
        full_memory=args.full_memory,
        progress=not args.quiet,
        command=command,
    )
    print(console_table(doc["rows"]))
    sc = doc.get("scaling")
    if sc and "error" not in sc:
        print(
            f"learner scaling (score(); Fréchet part alone): slope vs demonstrations "
            f"{sc['by_demos']['slope']:.2f}; {sc['by_demos']['slope_frechet']:.2f} (expected ~1), "
            f"vs partition length {sc['by_length']['slope']:.2f}; "
            f"{sc['by_length']['slope_frechet']:.2f} (expected ~2)"
        )
    print(
        f"wrote {Path(args.out) / 'BENCHMARKS.md'} and {Path(args.out) / 'benchmarks.json'} "
        f"({doc['wall_seconds']:.0f} s)"
    )
    return 0


def _display_path(path: str | Path) -> str:
    """``path`` relative to the working directory when inside it (no machine paths in
    the results), else as given."""
    try:
        rel = os.path.relpath(Path(path).resolve(), Path.cwd().resolve())
    except ValueError:
        return str(path)
    return str(path) if rel.startswith("..") else rel


def _argv_of(args: argparse.Namespace) -> list[str]:
    parts = []
    if args.fast:
        parts.append("--fast")
    parts += ["--out", _display_path(args.out)]
    if args.only:
        parts += ["--only", ",".join(args.only)]
    for flag in ("overwrite", "full_sweep", "full_memory"):
        if getattr(args, flag):
            parts.append("--" + flag.replace("_", "-"))
    return parts


def _rows_arg(text: str) -> list[str]:
    try:
        return parse_rows(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "bench",
        help="measure the performance targets, each against a baseline",
        description=(
            "Measure every performance target as a ratio against a baseline run "
            "side by side; write DIR/BENCHMARKS.md, DIR/benchmarks.json and "
            "DIR/learner_scaling.png. Rows: " + ", ".join(f"{k} {v}" for k, v in ROWS.items()) + "."
        ),
    )
    p.add_argument("--fast", action="store_true", help="small sizes for CI (a few minutes)")
    p.add_argument("--out", default=".", metavar="DIR", help="output directory (default: .)")
    p.add_argument("--overwrite", action="store_true", help="replace earlier results in DIR")
    p.add_argument(
        "--only",
        type=_rows_arg,
        default=None,
        metavar="ROW[,ROW]",
        help="run only these rows (ids or names, e.g. 1,3,scaling)",
    )
    p.add_argument(
        "--full-sweep",
        action="store_true",
        help="row 8: run the paper-scale sweep instead of extrapolating (about 30+ min)",
    )
    p.add_argument(
        "--full-memory",
        action="store_true",
        help="row 7: run every match of the default tournament (default mode runs 2)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p
