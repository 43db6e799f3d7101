"""``lfd-arena export-minari``: a tournament recording's rounds as Minari datasets
(:func:`harness.minari_export.export_recording`)."""

from __future__ import annotations

import argparse
import sys

from harness.minari_export import DECISIONS_KEY, GROUND_TRUTH_KEY, export_recording

__all__ = ["register"]

EPILOG = f"""\
what it writes:
  one Minari dataset per match and round of the recording (or of --match / --round), id
  PREFIX-MATCH-rROUND-v0 (PREFIX default lfd-arena/RUN), under DIR as Minari lays them out
  (DIR/lfd-arena/RUN-MATCH-rROUND-v0/data). Its episodes are the demonstrations the expert
  sent that round, as the learner saw them (observations, actions, rewards, terminations,
  truncations). Each episode's metadata holds, apart from them, the referee's ground truth
  ({GROUND_TRUTH_KEY}: modified or not, the attack, the steps) and the learner's
  decisions on its partitions ({DECISIONS_KEY}), as JSON. Needs the minari extra:
  pip install 'lfd-arena[minari]'.

examples:
  lfd-arena export-minari runs/RUN/tournament.mcap --out datasets
  lfd-arena export-minari runs/RUN/tournament.mcap --out datasets --match paper-vs-paper-seed100 --round 3
then, in Python:
  MINARI_DATASETS_PATH=datasets python -c "import minari; print(minari.list_local_datasets())"
"""


def run(args: argparse.Namespace) -> int:
    written = export_recording(
        args.recording,
        args.out,
        prefix=args.dataset_prefix,
        match=args.match,
        round=args.round,
        overwrite=args.overwrite,
        progress=not args.quiet,
    )
    if not args.quiet:
        episodes = sum(d.episodes for d in written)
        print(
            f"wrote {len(written)} Minari dataset(s), {episodes} episodes, under {args.out}",
            file=sys.stderr,
        )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export-minari",
        help="export a tournament recording's demonstrations as Minari datasets",
        description="Write a Minari dataset for every match and round of a tournament "
        "recording: the demonstrations the expert sent, with the ground truth and the "
        "learner's decisions in each episode's metadata. Reads only RUN.mcap; writes only "
        "DIR (through a temporary directory beside it, renamed when every dataset is done).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("recording", metavar="RUN.mcap", help="the tournament recording to export")
    p.add_argument(
        "--out", required=True, metavar="DIR", help="the directory to write the datasets in"
    )
    p.add_argument(
        "--dataset-prefix",
        metavar="NAME",
        help="the datasets' ids start with NAME (Minari's namespace/name syntax; "
        "default: lfd-arena/RUN)",
    )
    p.add_argument("--match", metavar="M", help="only match M")
    p.add_argument("--round", type=int, metavar="R", help="only round R (of every match)")
    p.add_argument(
        "--overwrite", action="store_true", help="replace DIR when it exists and is not empty"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    p.set_defaults(func=run)
