"""``lfd-arena audit``: summarize or audit a recording (:func:`recordings.cli.audit_command`)."""

from __future__ import annotations

import argparse

from recordings.cli import audit_command

__all__ = ["register"]

EPILOG = """\
examples:
  lfd-arena audit out/run.mcap                          summary
  lfd-arena audit out/run.mcap --trajectory 17 --round 2
  lfd-arena audit out/run.mcap --detection
  lfd-arena audit out/sweep/sweep.mcap --detection --learner repair
  lfd-arena audit out/run.mcap --export decisions.csv   (or .parquet)
"""


def run(args: argparse.Namespace) -> int:
    return audit_command(
        args.recording,
        trajectory=args.trajectory,
        detection=args.detection,
        export=args.export,
        round=args.round,
        match=args.match,
        learner=args.learner,
        overwrite=args.overwrite,
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "audit",
        help="summarize or audit a recording (RUN.mcap)",
        description="Summarize a recording, tell the full story of one demonstration, score "
        "the learner's detection of modified partitions, or export its decisions.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("recording", metavar="RUN.mcap", help="the recording to read")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--trajectory",
        type=int,
        metavar="ID",
        help="story of demonstration ID: modification, partition decisions, round outcome",
    )
    mode.add_argument(
        "--detection",
        action="store_true",
        help="confusion matrix, precision and recall of rejecting modified partitions",
    )
    mode.add_argument(
        "--export",
        metavar="FILE",
        help="write one row per decision with a `modified` ground-truth column "
        "(CSV; Parquet when FILE ends in .parquet)",
    )
    p.add_argument("--round", type=int, metavar="R", help="only round R")
    p.add_argument("--match", metavar="M", help="only match M")
    p.add_argument(
        "--learner",
        default="",
        metavar="NAME",
        help="the decisions a sweep recorded for its variant NAME (partition-rule, repair) "
        "instead of the refereed learner's (default: the refereed learner's: a tournament "
        "match's learner, a sweep's defended variant)",
    )
    p.add_argument(
        "--overwrite", action="store_true", help="with --export: replace an existing FILE"
    )
    p.set_defaults(func=run)
