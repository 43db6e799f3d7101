"""Run every command that reads a recording on one damaged file and check what it did.

:class:`Checker` writes a case's bytes to a file, then calls the library reader
(:func:`recordings.reader.open_recording`, read to the end) and the ``lfd-arena`` command in
process (:func:`harness.cli.main`, stdout and stderr captured) for ``audit`` (summary,
``--detection``, ``--trajectory``, ``--export``), ``replay`` and ``recover``. Each must
succeed or fail with exactly one line ``lfd-arena: error: ...`` and exit code 2 (the
library: a one-line :class:`RecordingError`), within a time and a traced-memory bound, and
must leave no output file after a failure (an existing one unchanged), nor a temporary one.
``recover`` must keep every message of the chunks that end before the damage.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import shutil
import signal
import time
import traceback
import tracemalloc
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import harness.cli as cli
from recordings import RecordingError, open_recording
from tests.recordings import fuzz
from tests.recordings.fuzz_corpus import Case

__all__ = ["COMMANDS", "Checker", "Figures", "one_parser"]

TIME_LIMIT_S = 10.0
"""Per command and case: a reader that takes longer is taken to hang."""
MEMORY_LIMIT = 64 << 20
"""Per command and case: the most memory (traced Python allocations, which include every
``bytes`` buffer a decompressor makes) a command may allocate at once on the small files."""
SENTINEL = b"an earlier output that a failed command must leave alone\n"
TRAJECTORY = "2"
"""A demonstration of the base recording (modified, with decisions)."""

COMMANDS: dict[str, tuple[Callable[[str, Path], list[str]], str | None]] = {
    "library open_recording": (lambda src, out: [], None),
    "audit": (lambda src, out: ["audit", src], None),
    "audit --detection": (lambda src, out: ["audit", src, "--detection"], None),
    "audit --trajectory": (lambda src, out: ["audit", src, "--trajectory", TRAJECTORY], None),
    "audit --export": (lambda src, out: ["audit", src, "--export", str(out)], "decisions.csv"),
    "replay": (lambda src, out: ["replay", src, "--out", str(out), "-q"], "replay.rrd"),
    "recover": (lambda src, out: ["recover", src, "-o", str(out)], "recovered.mcap"),
}
"""Name -> (argv of ``lfd-arena`` for the recording and the output path, output file name)."""


TRACED = ("library open_recording", "recover")
"""The commands whose memory is traced (tracing triples the time of a case): the library's
reader read to the end (every chunk decompressed, every message decoded: what ``audit``
and ``replay`` read) and ``recover`` (its own walk over the file)."""


class CaseTimeout(BaseException):
    """Raised by the alarm: a BaseException, so that no ``except Exception`` (nor the
    command's own handling of OSError, which TimeoutError is) can swallow it."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def on_alarm(signum: int, frame: Any) -> None:
        raise CaseTimeout(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@dataclasses.dataclass
class Figures:
    """Per command: cases that succeeded, cases that failed with one line; the slowest case
    and the largest traced peak over all commands."""

    succeeded: dict[str, int] = dataclasses.field(default_factory=dict)
    one_line: dict[str, int] = dataclasses.field(default_factory=dict)
    seconds: dict[str, float] = dataclasses.field(default_factory=dict)
    cases: int = 0
    max_seconds: float = 0.0
    max_seconds_case: str = ""
    max_bytes: int = 0
    max_bytes_case: str = ""
    max_case_seconds: float = 0.0
    """All commands on one case."""

    def add(self, command: str, ok: bool, seconds: float, peak: int, case: str) -> None:
        table = self.succeeded if ok else self.one_line
        table[command] = table.get(command, 0) + 1
        self.seconds[command] = self.seconds.get(command, 0.0) + seconds
        if seconds > self.max_seconds:
            self.max_seconds, self.max_seconds_case = seconds, f"{command} on {case}"
        if peak > self.max_bytes:
            self.max_bytes, self.max_bytes_case = peak, f"{command} on {case}"

    def text(self) -> str:
        lines = [f"{self.cases} damaged recordings"]
        for command in COMMANDS:
            ok, err = self.succeeded.get(command, 0), self.one_line.get(command, 0)
            total = self.seconds.get(command, 0.0)
            lines.append(f"  {command}: {ok} succeeded, {err} one-line errors ({total:.1f} s)")
        lines.append(f"  slowest command: {self.max_seconds:.3f} s ({self.max_seconds_case})")
        lines.append(f"  slowest case, all commands: {self.max_case_seconds:.3f} s")
        lines.append(
            f"  largest traced peak: {self.max_bytes / 2**20:.1f} MiB ({self.max_bytes_case})"
        )
        return "\n".join(lines)


@contextlib.contextmanager
def one_parser() -> Iterator[None]:
    """``lfd-arena``'s argument parser built once for many calls of :func:`harness.cli.main`
    (building it takes longer than a command on a small file); argparse parsers keep no
    state between ``parse_args`` calls."""
    build = cli.build_parser
    parser = build()
    cli.build_parser = lambda: parser
    try:
        yield
    finally:
        cli.build_parser = build


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``lfd-arena ARGV`` in this process: (exit code, stdout, stderr). Any exception but
    SystemExit propagates (it would be a traceback)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:  # argparse
            rc = exc.code if isinstance(exc.code, int) else 2
    return rc, out.getvalue(), err.getvalue()


def read_all(path: str) -> None:
    """The library's reader, every accessor and every message."""
    with open_recording(path) as rec:
        rec.summary()
        rec.metadata_records()
        rec.run_config()
        rec.versions()
        rec.decision_learners()
        for _ in rec.entries():
            pass


def measured(fn: Callable[[], Any], *, trace: bool) -> tuple[Any, BaseException | None, float, int]:
    """(result, exception raised or None, seconds, peak traced bytes or 0 unless ``trace``)
    of ``fn()``."""
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    result, error = None, None
    try:
        with time_limit(TIME_LIMIT_S):
            result = fn()
    except (Exception, CaseTimeout) as exc:
        error = exc
    seconds = time.perf_counter() - t0
    peak = 0
    if trace:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return result, error, seconds, peak


class Checker:
    def __init__(self, workdir: Path, figures: Figures) -> None:
        self.src = workdir / "damaged.mcap"
        self.out = workdir / "out"
        self.figures = figures
        self._messages: dict[bytes, list[tuple[int, fuzz.Msg]]] = {}

    def check(self, case: Case, *, existing: bool) -> list[str]:
        """Every command on ``case``; the problems found (none: all is well). ``existing``:
        the output files exist before each command, which is given ``--overwrite``."""
        self.src.write_bytes(case.data)
        problems: list[str] = []
        before = sum(self.figures.seconds.values())
        self.out.mkdir(exist_ok=True)
        for command, (argv_of, out_name) in COMMANDS.items():
            for p in self.out.iterdir():
                shutil.rmtree(p) if p.is_dir() else p.unlink()
            out = self.out / (out_name or "none")
            if out_name is None:
                argv = argv_of(str(self.src), out)
            else:
                argv = [*argv_of(str(self.src), out), *(["--overwrite"] if existing else [])]
                if existing:
                    out.write_bytes(SENTINEL)
            found = self._run(command, argv, case)
            if out_name is not None:
                found += self._outputs(out, self._ok, existing)
            if command == "recover" and not found:
                found += self._recovered(case, out if self._ok else None)
            problems += [f"{command}: {p}" for p in found]
        self.figures.cases += 1
        spent = sum(self.figures.seconds.values()) - before
        self.figures.max_case_seconds = max(self.figures.max_case_seconds, spent)
        return problems

    def _run(self, command: str, argv: list[str], case: Case) -> list[str]:
        self._ok = False
        if not argv:
            _, exc, seconds, peak = measured(lambda: read_all(str(self.src)), trace=True)
            rc, err = (0, "") if exc is None else (2, f"lfd-arena: error: {exc}\n")
            if exc is not None and not isinstance(exc, RecordingError):
                return [_traceback(exc)]
        else:
            res, exc, seconds, peak = measured(lambda: run_cli(argv), trace=command in TRACED)
            if exc is not None:
                return [_traceback(exc)]
            rc, _, err = res
        self._ok = rc == 0
        problems = []
        if seconds > TIME_LIMIT_S:
            problems.append(f"took {seconds:.1f} s")
        if peak > MEMORY_LIMIT:
            problems.append(f"allocated {peak / 2**20:.0f} MiB at once")
        if "Traceback" in err:
            problems.append(f"traceback on stderr: {err[-500:]}")
        if rc == 2:
            lines = err.rstrip("\n").split("\n")
            if len(lines) != 1 or not lines[0].startswith("lfd-arena: error: "):
                problems.append(f"exit 2 but stderr is not one error line: {err[:500]!r}")
        elif rc != 0:
            problems.append(f"exit code {rc}: {err[:500]!r}")
        self.figures.add(command, rc == 0, seconds, peak, case.name)
        return problems

    def _outputs(self, out: Path, ok: bool, existing: bool) -> list[str]:
        problems = []
        leftovers = sorted(p.name for p in self.out.iterdir() if p != out)
        if leftovers:
            problems.append(f"left files behind: {leftovers}")
        if ok:
            if not out.exists():
                problems.append("succeeded without writing its output")
        elif existing:
            if not out.exists() or out.read_bytes() != SENTINEL:
                problems.append("a failed run changed the existing output file")
        elif out.exists():
            problems.append("a failed run left an output file")
        return problems

    def _recovered(self, case: Case, out: Path | None) -> list[str]:
        """Every message of a chunk (or message record) that ends before the damage is in
        the recovered file, in order and unchanged."""
        k = case.damage_at
        if case.reference not in self._messages:  # a few references for the whole corpus
            self._messages[case.reference] = fuzz.messages(case.reference)
        intact = [m for end, m in self._messages[case.reference] if end <= k]
        if out is None:
            return (
                [f"failed, though {len(intact)} messages end before the damage at {k}"]
                if intact
                else []
            )
        got = [m for _, m in fuzz.messages(out.read_bytes())]
        if got[: len(intact)] != intact:
            return [f"kept {len(got)} messages, not the {len(intact)} before the damage at {k}"]
        return []


def _traceback(exc: BaseException) -> str:
    text = "".join(traceback.format_exception(exc)[-6:])
    return f"raised {type(exc).__name__} (a traceback for the user):\n{text}"
