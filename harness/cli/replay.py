"""``lfd-arena replay``: a Rerun recording (.rrd) of a run (:func:`recordings.cli.replay_command`)."""

from __future__ import annotations

import argparse

from recordings.cli import replay_command

__all__ = ["register"]

EPILOG = """\
examples:
  lfd-arena replay out/run.mcap                         writes out/run.rrd
  lfd-arena replay out/run.mcap --match m0 --round 2 --out round2.rrd
  lfd-arena replay out/run.mcap --trajectory 17 --spawn  (needs a display)
then: rerun out/run.rrd   or, headless:   rerun --serve-web --bind 127.0.0.1 out/run.rrd
"""


def run(args: argparse.Namespace) -> int:
    return replay_command(
        args.recording,
        out=args.out,
        spawn=args.spawn,
        match=args.match,
        round=args.round,
        trajectory=args.trajectory,
        quiet=args.quiet,
        overwrite=args.overwrite,
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="write a Rerun recording (.rrd) of a run, to replay it in the Rerun viewer",
        description="Replay a recording in Rerun: the demonstrations' lander paths cut into "
        "partitions (green clean, red modified) with the learner's verdicts, the evaluation "
        "episodes, per-round scalars and a log of the decisions. Reads only RUN.mcap.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("recording", metavar="RUN.mcap", help="the recording to replay")
    p.add_argument(
        "--out", metavar="FILE.rrd", help="the Rerun file to write (default: RUN.rrd next to it)"
    )
    p.add_argument(
        "--spawn",
        action="store_true",
        help="open the native Rerun viewer on the file afterwards (needs a display)",
    )
    p.add_argument("--match", metavar="M", help="only match M")
    p.add_argument("--round", type=int, metavar="R", help="only round R")
    p.add_argument("--trajectory", type=int, metavar="ID", help="only demonstration ID")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--overwrite", action="store_true", help="replace an existing FILE.rrd")
    p.set_defaults(func=run)
