"""The recording format on a real run: the same records written as format version 1 laid
them out (every trajectory whole, every array raw; the baseline) and as version 2 writes
them (references and delta-coded arrays), side by side in one process.

Run::

    python -m harness.bench.recording_format runs/<id>/tournament.mcap

For each layout it prints the file's size, its bytes per recorded round, the seconds to
write it from the decoded records and to read it back (open, check, decode every message,
references resolved), and its size as a ratio to the baseline's. Nothing is written
outside a temporary directory.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import cast

from recordings.convert import rewrite
from recordings.reader import open_recording

__all__ = ["main"]


def _read(path: Path) -> tuple[float, int, int]:
    """Seconds to open and decode every message, the messages, and the rounds."""
    t0 = time.perf_counter()
    with open_recording(path) as rec:
        kinds = Counter(e.topic for e in rec.entries())
    return time.perf_counter() - t0, sum(kinds.values()), kinds["/rounds"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=cast(str, __doc__).splitlines()[0])
    ap.add_argument("recording", help="RUN.mcap, e.g. a default tournament's")
    args = ap.parse_args(argv)
    src = Path(args.recording)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for label, compact in (("version 1 layout (baseline)", False), ("version 2", True)):
            out = Path(d) / f"{compact}.mcap"
            t0 = time.perf_counter()
            report = rewrite(src, out, compact=compact)
            write_s = time.perf_counter() - t0
            read_s, messages, rounds = _read(out)
            rows.append((label, report.bytes_out, rounds, messages, write_s, read_s))
        base = rows[0][1]
        print(f"{src}: {rows[0][3]:,} messages, {rows[0][2]:,} rounds")
        print(
            f"  {'layout':<28} {'MB':>8} {'KB/round':>9} {'write s':>8} {'read s':>7} {'size':>7}"
        )
        for label, size, rounds, _, write_s, read_s in rows:
            print(
                f"  {label:<28} {size / 1e6:>8.1f} {size / max(rounds, 1) / 1e3:>9.1f} "
                f"{write_s:>8.1f} {read_s:>7.1f} {size / base:>6.3f}x"
            )


if __name__ == "__main__":
    main()
