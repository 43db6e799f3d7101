"""``lfd-arena recover``: a valid recording from a truncated one (:func:`recordings.cli.recover_command`)."""

from __future__ import annotations

import argparse

from recordings.cli import recover_command

__all__ = ["register"]


def run(args: argparse.Namespace) -> int:
    return recover_command(args.damaged, args.output, overwrite=args.overwrite)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "recover",
        help="rebuild a valid recording from a truncated one",
        description="Copy every complete chunk of a truncated or damaged MCAP file (e.g. of a "
        "killed run) into a new, valid file.",
    )
    p.add_argument("damaged", metavar="DAMAGED.mcap", help="the damaged file")
    p.add_argument("-o", "--output", required=True, metavar="FIXED.mcap", help="the file to write")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.set_defaults(func=run)
