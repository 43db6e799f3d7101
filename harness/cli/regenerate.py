"""``lfd-arena regenerate``: rerun what ``results/`` and ``BENCHMARKS.md`` show (:mod:`harness.reproduce.regenerate`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["register"]


def _names(text: str) -> tuple[str, ...]:
    return tuple(x for x in text.replace(",", " ").split() if x)


def run(args: argparse.Namespace) -> int:
    from harness.reproduce.regenerate import regenerate, select

    if args.readme and (args.only or args.list):
        raise ValueError("--readme runs nothing: it takes neither --only nor --list")
    runs = select(args.only)
    if args.list:
        for r in runs:
            print(f"{r.name:26s} ~{r.minutes:3.0f} min  lfd-arena {' '.join(r.argv)}  ({r.what})")
        return 0
    root = Path(args.root)
    if not (root / "pyproject.toml").is_file():
        raise ValueError(f"{str(root)!r} is not the repository's root (no pyproject.toml)")
    from harness.reproduce.pages import page_paths, page_tables, update_pages

    if args.readme:
        print(f"{root}: {update_pages(root).summary()}")
        return 0
    if page_paths(root):  # bad markers are found before hours of runs, not after
        page_tables(root)
    try:
        seconds = regenerate(runs, root)
    except RuntimeError as exc:  # a run failed: its own output said why; results/ unchanged
        print(f"lfd-arena: error: {exc}", file=sys.stderr)
        return 1
    print(f"regenerated {', '.join(seconds)} in {sum(seconds.values()) / 60:.1f} min")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "regenerate",
        help="rerun every run behind results/ and BENCHMARKS.md (or the ones named)",
        description="Run each named run (default: all, hours on 2 cores) in a fresh process "
        "and replace results/NAME with its reports, JSON and plots once it has finished, then "
        "re-render the generated tables of README.md and of the documentation pages "
        "docs/**/*.md (between their <!-- generated: NAME --> markers) from results/; "
        "`--list` prints every run with its command and seeds, `--readme` re-renders those "
        "tables from results/ as they are, running nothing.",
    )
    p.add_argument("--only", type=_names, default=None, help="comma-separated run names")
    p.add_argument("--list", action="store_true", help="print the runs and their commands only")
    p.add_argument(
        "--readme",
        action="store_true",
        help="run nothing: rewrite the generated tables of README.md and docs/**/*.md from "
        "the JSON in results/ (the files each table is read from: "
        "harness.reproduce.tables.TABLES)",
    )
    p.add_argument("--root", default=".", help="the repository's root (default: .)")
    p.set_defaults(func=run)
