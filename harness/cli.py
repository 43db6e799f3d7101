"""The ``lfd-arena`` command.

Usage examples::

    lfd-arena sweep --fast --out out/sweep          # Table 1 in about a minute
    lfd-arena sweep --out out/sweep                 # default scale
    lfd-arena train-expert --algo dqn --out experts/dqn.zip
    lfd-arena audit out/sweep/sweep.mcap

Every user mistake (a value out of range, a missing or corrupt file) ends in one line
``lfd-arena: error: ...`` and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _build_parser() -> argparse.ArgumentParser:
    from harness import commands

    parser = argparse.ArgumentParser(
        prog="lfd-arena",
        description="Learn robustly from adversarial expert demonstrations on LunarLander: "
        "attacks, defences, games, tournaments, recordings.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    commands.register(sub)
    try:
        from recordings import cli as rec_cli
    except ImportError:  # pragma: no cover - recordings not installed
        rec_cli = None
    if rec_cli is not None:
        rec_cli.register(sub)
    try:
        from harness import bench
    except ImportError:  # pragma: no cover - bench module absent
        bench = None
    if bench is not None and hasattr(bench, "register"):
        bench.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("lfd-arena: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"lfd-arena: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
