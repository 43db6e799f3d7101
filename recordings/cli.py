"""The recording subcommands ``lfd-arena audit``, ``recover`` and ``replay`` (:func:`register`).

Every handler returns an exit code; user mistakes raise :class:`RecordingError` (a
``ValueError``), which the top-level ``lfd-arena`` command prints as one line and turns into
exit code 2.
"""

from __future__ import annotations

import argparse
from typing import Any

from recordings.errors import RecordingError

__all__ = ["register"]

_AUDIT_EPILOG = """\
examples:
  lfd-arena audit out/run.mcap                          summary
  lfd-arena audit out/run.mcap --trajectory 17 --round 2
  lfd-arena audit out/run.mcap --detection
  lfd-arena audit out/run.mcap --export decisions.csv   (or .parquet)
"""


_REPLAY_EPILOG = """\
examples:
  lfd-arena replay out/run.mcap                         writes out/run.rrd
  lfd-arena replay out/run.mcap --match m0 --round 2 --out round2.rrd
  lfd-arena replay out/run.mcap --trajectory 17 --spawn  (needs a display)
then: rerun out/run.rrd   or, headless:   rerun --serve-web --bind 127.0.0.1 out/run.rrd
"""


def register(subparsers: Any) -> None:
    """Add ``audit``, ``recover`` and ``replay`` to an argparse subparsers action."""
    audit = subparsers.add_parser(
        "audit",
        help="summarize or audit a recording (RUN.mcap)",
        description="Summarize a recording, tell the full story of one demonstration, score "
        "the learner's detection of modified partitions, or export its decisions.",
        epilog=_AUDIT_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    audit.add_argument("recording", metavar="RUN.mcap", help="the recording to read")
    mode = audit.add_mutually_exclusive_group()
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
    audit.add_argument("--round", type=int, metavar="R", help="only round R")
    audit.add_argument("--match", metavar="M", help="only match M")
    audit.add_argument(
        "--overwrite", action="store_true", help="with --export: replace an existing FILE"
    )
    audit.set_defaults(func=_audit)

    recover = subparsers.add_parser(
        "recover",
        help="rebuild a valid recording from a truncated one",
        description="Copy every complete chunk of a truncated or damaged MCAP file (e.g. of a "
        "killed run) into a new, valid file.",
    )
    recover.add_argument("damaged", metavar="DAMAGED.mcap", help="the damaged file")
    recover.add_argument(
        "-o", "--output", required=True, metavar="FIXED.mcap", help="the file to write"
    )
    recover.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    recover.set_defaults(func=_recover)

    replay = subparsers.add_parser(
        "replay",
        help="write a Rerun recording (.rrd) of a run, to replay it in the Rerun viewer",
        description="Replay a recording in Rerun: the demonstrations' lander paths cut into "
        "partitions (green clean, red modified) with the learner's verdicts, the evaluation "
        "episodes, per-round scalars and a log of the decisions. Reads only RUN.mcap.",
        epilog=_REPLAY_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    replay.add_argument("recording", metavar="RUN.mcap", help="the recording to replay")
    replay.add_argument(
        "--out", metavar="FILE.rrd", help="the Rerun file to write (default: RUN.rrd next to it)"
    )
    replay.add_argument(
        "--spawn",
        action="store_true",
        help="open the native Rerun viewer on the file afterwards (needs a display)",
    )
    replay.add_argument("--match", metavar="M", help="only match M")
    replay.add_argument("--round", type=int, metavar="R", help="only round R")
    replay.add_argument("--trajectory", type=int, metavar="ID", help="only demonstration ID")
    replay.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    replay.add_argument("--overwrite", action="store_true", help="replace an existing FILE.rrd")
    replay.set_defaults(func=_replay)


def _audit(args: argparse.Namespace) -> int:
    from recordings import audit
    from recordings.reader import open_recording

    filtered = args.round is not None or args.match is not None
    selected = args.trajectory is not None or args.detection or args.export is not None
    if filtered and not selected:
        raise RecordingError("--round and --match need --trajectory, --detection or --export")
    if args.overwrite and args.export is None:
        raise RecordingError("--overwrite needs --export")
    with open_recording(args.recording) as rec:
        if args.trajectory is not None:
            text = audit.trajectory_story(rec, args.trajectory, round=args.round, match=args.match)
        elif args.detection:
            text = audit.detection(rec, match=args.match, round=args.round).text()
        elif args.export is not None:
            n = audit.export_decisions(
                rec, args.export, overwrite=args.overwrite, match=args.match, round=args.round
            )
            text = f"wrote {n} decisions to {args.export}"
        else:
            text = audit.summary_text(rec)
    print(text)
    return 0


def _recover(args: argparse.Namespace) -> int:
    from recordings.recovery import recover

    report = recover(args.damaged, args.output, overwrite=args.overwrite)
    print(report.text())
    return 0


def _replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from recordings.replay import replay_to_rrd

    src = Path(args.recording)
    out = Path(args.out) if args.out is not None else src.with_suffix(".rrd")
    if out.exists() and not args.overwrite:
        raise RecordingError(f"{out}: already exists (use --overwrite to replace it)")
    path = replay_to_rrd(
        src,
        out,
        match=args.match,
        round=args.round,
        trajectory=args.trajectory,
        progress=not args.quiet,
        spawn=args.spawn,
    )
    if not args.quiet:
        size = path.stat().st_size
        print(f"wrote {path} ({size / 1e6:.1f} MB); open it with `rerun {path}`")
    return 0
