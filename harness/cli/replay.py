"""``lfd-arena replay``: a Rerun recording (.rrd) of a run (:func:`recordings.cli.replay_command`)."""

from __future__ import annotations

import argparse

from recordings.cli import replay_command

__all__ = ["register"]

EPILOG = """\
what it writes:
  by default, what a viewer opens quickly: every match's per-round series (sigma_adv, who
  won, o and f per partition against their thresholds, mean reward) and round outcomes,
  plus the paths of ONE match: the first to play a round (its id is printed; `lfd-arena
  audit RUN.mcap` lists them all). --match M draws match M's instead, --all every match's
  (slower to write and to open: about 3 MB a default-size match). The viewer shows a tab per
  drawn match and a tab "every match" of the series side by side.

examples:
  lfd-arena replay out/run.mcap                         writes out/run.rrd (one match's paths)
  lfd-arena replay out/run.mcap --match m0 --round 2 --out round2.rrd
  lfd-arena replay out/run.mcap --all --out all.rrd     every match's paths
  lfd-arena replay out/run.mcap --trajectory 17 --spawn  (needs a display)
then: rerun out/run.rrd   or, headless:   rerun --serve-web --bind 127.0.0.1 out/run.rrd
"""


def run(args: argparse.Namespace) -> int:
    return replay_command(
        args.recording,
        out=args.out,
        spawn=args.spawn,
        match=args.match,
        all_matches=args.all,
        round=args.round,
        trajectory=args.trajectory,
        quiet=args.quiet,
        overwrite=args.overwrite,
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="write a Rerun recording (.rrd) of a run, to replay it in the Rerun viewer",
        description="Replay a recording in Rerun: a match's demonstrations as lander paths cut "
        "into partitions (green clean, red modified) with the learner's verdicts and the "
        "modified steps, its evaluation episodes and a log of its decisions; every match's "
        "per-round series and outcomes. Reads only RUN.mcap.",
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
    p.add_argument(
        "--match",
        metavar="M",
        help="draw the paths of match M (default: the first match to play a round)",
    )
    p.add_argument(
        "--all",
        action="store_true",
        help="draw the paths of every match (excludes --match)",
    )
    p.add_argument("--round", type=int, metavar="R", help="only round R (of every match)")
    p.add_argument(
        "--trajectory",
        type=int,
        metavar="ID",
        help="only demonstration ID and the rounds holding it",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--overwrite", action="store_true", help="replace an existing FILE.rrd")
    p.set_defaults(func=run)
