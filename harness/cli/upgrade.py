"""``lfd-arena upgrade``: a recording rewritten in the current format
(:func:`recordings.convert.rewrite`)."""

from __future__ import annotations

import argparse

from recordings.convert import rewrite

__all__ = ["register"]


def run(args: argparse.Namespace) -> int:
    report = rewrite(args.recording, args.output, overwrite=args.overwrite)
    print(
        f"wrote {args.output}: {report.messages} messages, {report.bytes_out / 1e6:.1f} MB "
        f"({report.ratio:.2f}x of {report.bytes_in / 1e6:.1f} MB)"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "upgrade",
        help="rewrite a recording of an earlier format in the current one",
        description="Read every record of RUN.mcap (any format version this lfd-arena reads) "
        "and write them, in the same order, in the current format: repeated clean "
        "trajectories and demonstrations as references, states and paths delta-coded. The "
        "records read back are the same.",
    )
    p.add_argument("recording", metavar="RUN.mcap", help="the recording to rewrite")
    p.add_argument("-o", "--output", required=True, metavar="NEW.mcap", help="the file to write")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.set_defaults(func=run)
