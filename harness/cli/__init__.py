"""The ``lfd-arena`` command: one module of this package per subcommand, all registered in
:data:`COMMANDS`; :data:`EXAMPLES` (shown by ``lfd-arena --help``) is its usage.

Every user mistake (a value out of range, a missing or corrupt file) ends in one line
``lfd-arena: error: ...`` and exit code 2. A full disk (a fault of the machine, not of the
input) ends in one line too, saying what is kept and how to go on, and exit code 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from harness.cli import (
    audit,
    bench,
    export_minari,
    recover,
    regenerate,
    replay,
    sweep,
    tournament,
    train_expert,
    upgrade,
)
from harness.cli.loopback import LOOPBACK_ENV, loopback_only

__all__ = ["COMMANDS", "EXAMPLES", "LOOPBACK_ENV", "build_parser", "loopback_only", "main"]

COMMANDS = (
    tournament,
    sweep,
    train_expert,
    audit,
    recover,
    upgrade,
    replay,
    export_minari,
    bench,
    regenerate,
)
"""Every subcommand, in the order ``lfd-arena --help`` lists them: each module's
``register(subparsers)`` adds its parser and sets its handler as ``func``."""

EXAMPLES = """\
examples:
  lfd-arena tournament --fast --out runs        the main job, a tiny preset (about a minute)
  lfd-arena tournament --out runs               every expert vs every learner strategy
  lfd-arena tournament --resume runs/RUN_ID     continue an interrupted run
  lfd-arena sweep --fast --out out/sweep        Table 1 in about a minute
  lfd-arena sweep --out out/sweep               default scale
  lfd-arena train-expert --algo dqn --out experts/dqn.zip
  lfd-arena audit out/sweep/sweep.mcap
  lfd-arena replay runs/RUN_ID/tournament.mcap
  lfd-arena export-minari runs/RUN_ID/tournament.mcap --out datasets
  lfd-arena bench --fast --out /tmp/bench
  lfd-arena regenerate --list                   every run behind results/, with its command
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lfd-arena",
        description="Learn robustly from adversarial expert demonstrations on LunarLander:\n"
        "attacks, defences, games, tournaments, recordings.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("lfd-arena: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        from harness.outputs import disk_full, out_of_space

        full = disk_full(exc)
        if full is not None:
            print(
                f"lfd-arena: error: {out_of_space(full, 'nothing more was written')}",
                file=sys.stderr,
            )
            return 1
        # an error raised inside a Ray task arrives wrapped: report the original one
        cause = getattr(exc, "cause", None)
        if isinstance(cause, ValueError | OSError):
            exc = cause
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"lfd-arena: error: {msg}", file=sys.stderr)
        return 2
