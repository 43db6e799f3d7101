"""Replay of a recording to Rerun: the default replay (every match's series, one match's
paths) vs ``--all`` (every match's paths, the baseline) vs the per-point writer, side by side.

    lfd-arena tournament --out /tmp/t --replay false          # a default tournament
    python -m harness.bench.replay_writers /tmp/t/<run-id>/tournament.mcap
    python -m harness.bench.replay_writers --synthetic    # a tournament-sized synthetic run
    python -m harness.bench.replay_writers RUN.mcap --skip-old  # default and --all only

Every writer runs in this process on the same recording, one after the other. ``default``
and ``--all`` are the committed ``recordings/replay.py`` (``lfd-arena replay RUN.mcap`` and
``lfd-arena replay RUN.mcap --all``); ``--all`` is the named baseline the default is compared
with. The per-point writer (one ``log`` call per partition, verdict marker and modified-step
set, every match's paths) is ``recordings/replay.py`` as of commit ``--old-ref``, read with
``git show`` and imported under another name, so nothing of it is copied here. For each it
prints the seconds to write the ``.rrd`` (reading the recording included), its size, the
MCAP size, their ratio, the chunk count (from ``rerun rrd stats``, else by reading the file
with ``rerun.chunk.RrdReader``) and whether ``rerun rrd verify`` and ``rerun rrd stats``
accept the file; then the seconds the reader alone takes to open the recording and read
what the default replay reads (the floor of that replay through ``recordings.reader``). Figures are
printed, not asserted; the ``.rrd`` files are written to a temporary directory and deleted.
Needs a source checkout (``git`` history; ``--synthetic`` also the tests' recording
factories).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, cast

from recordings import replay as bulk

ROOT = Path(__file__).resolve().parents[2]
"""The source checkout (for ``git show`` and, with ``--synthetic``, the tests' factories)."""

OLD_REF = "95a0dab70dcc63752c92f888721495bc935a39bd"
"""The last commit whose replay logged one entity per partition."""


def _error(msg: str) -> int:
    print(f"lfd-arena: error: {msg}", file=sys.stderr)
    return 2


def old_replay(ref: str) -> ModuleType:
    """``recordings/replay.py`` at ``ref``, imported as ``_replay_per_point``."""
    src = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{ref}:recordings/replay.py"],
        capture_output=True,
        text=True,
    )
    if src.returncode != 0:
        raise ValueError(f"git show {ref}:recordings/replay.py failed: {src.stderr.strip()}")
    spec = importlib.util.spec_from_loader("_replay_per_point", loader=None)
    assert spec is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    exec(compile(src.stdout, f"{ref[:8]}:recordings/replay.py", "exec"), mod.__dict__)
    return mod


def _rerun(*args: str) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    return subprocess.run(
        [exe, *args],
        capture_output=True,
        text=True,
        timeout=900,
        env=dict(os.environ, RERUN_ANALYTICS="false"),
    )


def _first_line(out: subprocess.CompletedProcess[str]) -> str:
    lines = [ln for ln in (out.stdout + out.stderr).splitlines() if ln.strip()]
    return lines[0] if lines else ""


def _last_line(out: subprocess.CompletedProcess[str]) -> str:
    lines = [ln for ln in (out.stdout + out.stderr).splitlines() if ln.strip()]
    return (lines[-1] if lines else "")[-110:]


def _stats_verdict(stats: subprocess.CompletedProcess[str]) -> str:
    """``rerun rrd stats`` exits 0 even when it cannot read the chunk index: it logs an
    ERROR line and counts chunks the slow way. Both count as failures here."""
    errors = [ln for ln in stats.stderr.splitlines() if "ERROR" in ln]
    if stats.returncode != 0:
        return f"FAILED: {_last_line(stats)}"
    if errors:
        return "ERROR: " + _gist(re.sub(r"\x1b\[[0-9;]*m", "", errors[0]).split(": ", 1)[-1])
    return "ok"


def _gist(line: str) -> str:
    """``what failed ... : root cause`` of a long error line, without the file's path."""
    line = re.sub(r'^"[^"]*": ', "", line)
    head = line.split(' from "', 1)[0].split(": ", 1)[0]
    cause = line.rsplit(": ", 1)[-1]
    return f"{head[:60]}: {cause[:40]}" if cause != line else head[:100]


Writer = Callable[[Path, Path], Any]
"""Writes the replay of an MCAP file (first argument) to an ``.rrd`` (second)."""


def writers(old: ModuleType | None) -> list[tuple[str, Writer]]:
    """The writers measured, by name: the default replay, ``--all`` (the baseline) and, given
    ``old``, the per-point writer."""
    rows: list[tuple[str, Writer]] = [
        ("default", lambda src, dst: bulk.replay_to_rrd(src, dst, progress=False)),
        (
            "--all",
            lambda src, dst: bulk.replay_to_rrd(src, dst, all_matches=True, progress=False),
        ),
    ]
    if old is not None:
        rows.append(("per-point", lambda src, dst: old.replay_to_rrd(src, dst, progress=False)))
    return rows


def reader_floor(mcap: Path) -> float:
    """Seconds to open ``mcap`` and read what the default replay reads (every match's
    overview topics, the drawn match's paths: ``recordings.replay_collect.collect``)."""
    from recordings.reader import open_recording
    from recordings.replay_collect import Selection, collect

    t0 = time.perf_counter()
    with open_recording(mcap) as rec:
        collect(rec, Selection())
    return time.perf_counter() - t0


def measure(name: str, write: Writer, mcap: Path, out_dir: Path) -> dict[str, Any]:
    rrd = out_dir / f"{name.strip('-')}.rrd"
    t0 = time.perf_counter()
    write(mcap, rrd)
    seconds = time.perf_counter() - t0
    verify = _rerun("rrd", "verify", str(rrd))
    stats = _rerun("rrd", "stats", str(rrd))
    found = re.search(r"^num_chunks = (\d.*)$", stats.stdout, flags=re.M)
    if stats.returncode == 0 and found:
        chunks, how = int(re.sub(r"\D", "", found.group(1))), "rrd stats"
    else:
        try:
            from rerun.chunk import RrdReader

            chunks, how = sum(1 for _ in RrdReader(rrd).stream()), "RrdReader"
        except Exception as exc:  # the file may be unreadable: that is a finding
            chunks, how = -1, f"unreadable: {exc}"[:80]
    row = {
        "writer": name,
        "seconds": seconds,
        "rrd_mb": rrd.stat().st_size / 1e6,
        "mcap_mb": mcap.stat().st_size / 1e6,
        "chunks": chunks,
        "chunks_from": how,
        "verify": "ok" if verify.returncode == 0 else f"FAILED: {_gist(_first_line(verify))}",
        "stats": _stats_verdict(stats),
    }
    rrd.unlink()
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=cast(str, __doc__).splitlines()[0])
    ap.add_argument("recording", nargs="?", help="RUN.mcap (e.g. a default tournament's)")
    ap.add_argument(
        "--synthetic",
        action="store_true",
        help="build a recording with a default tournament's message counts instead",
    )
    ap.add_argument("--old-ref", default=OLD_REF, help="git commit of the per-point writer")
    ap.add_argument("--skip-old", action="store_true", help="measure the default and --all only")
    args = ap.parse_args(argv)
    os.environ.setdefault("RERUN_ANALYTICS", "false")

    import rerun  # heavy: imported once the arguments are read

    with tempfile.TemporaryDirectory(prefix="replay_writers.") as tmp:
        if args.synthetic:
            from tests.recordings.factories import write_tournament_sized_run

            mcap = Path(tmp) / "synthetic.mcap"
            write_tournament_sized_run(mcap)
        elif args.recording:
            mcap = Path(args.recording)
            if not mcap.is_file():
                return _error(f"{mcap}: no such file")
        else:
            return _error("give RUN.mcap or --synthetic")
        old = None
        if not args.skip_old:
            try:
                old = old_replay(args.old_ref)
            except ValueError as exc:
                return _error(str(exc))
        try:
            floor = reader_floor(mcap)  # first: not after --all's gigabyte and more
            rows = [measure(name, w, mcap, Path(tmp)) for name, w in writers(old)]
        except ValueError as exc:  # RecordingError: a bad recording
            return _error(str(exc))

    print(
        f"recording: {mcap.name if args.synthetic else mcap} ({rows[0]['mcap_mb']:.1f} MB); "
        f"rerun-sdk {rerun.__version__}; {os.cpu_count()} cores; "
        f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    _table(rows)
    by = {r["writer"]: r for r in rows}
    new, base = by["default"], by["--all"]
    print(
        f"default vs --all (the baseline): {base['seconds'] / new['seconds']:.1f}x faster "
        f"({new['seconds']:.1f} s vs {base['seconds']:.1f} s), "
        f"{base['rrd_mb'] / new['rrd_mb']:.1f}x smaller "
        f"({new['rrd_mb']:.1f} MB vs {base['rrd_mb']:.1f} MB)"
    )
    print(
        f"the reader alone (open, read what the default replay reads): {floor:.1f} s, "
        f"{100 * floor / new['seconds']:.0f}% of the default's seconds"
    )
    if "per-point" in by:
        old_row = by["per-point"]
        print(
            f"--all vs per-point: {old_row['seconds'] / base['seconds']:.1f}x faster, "
            f"{old_row['rrd_mb'] / base['rrd_mb']:.1f}x smaller, "
            f"{old_row['chunks'] / max(base['chunks'], 1):.0f}x fewer chunks"
        )
    return 0


def _table(rows: list[dict[str, Any]]) -> None:
    print(
        "| writer | seconds | .rrd MB | .mcap MB | .rrd / .mcap | chunks | rrd verify | rrd stats |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        chunks = f"{r['chunks']:,}" if r["chunks"] >= 0 else "?"
        if r["chunks_from"] != "rrd stats":
            chunks += f" ({r['chunks_from']})"
        print(
            f"| {r['writer']} | {r['seconds']:.1f} | {r['rrd_mb']:.1f} | {r['mcap_mb']:.1f} | "
            f"{r['rrd_mb'] / r['mcap_mb']:.2f} | {chunks} | {r['verify']} | {r['stats']} |"
        )


if __name__ == "__main__":
    raise SystemExit(main())
