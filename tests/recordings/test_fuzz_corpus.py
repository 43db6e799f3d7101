"""Fuzz every command that reads a recording with damaged copies of a real one.

The fixed-seed corpus (:func:`tests.recordings.fuzz_corpus.build_corpus`, seed
:data:`SEED`) runs in the default suite, one test per damaged file; each file goes through
the library reader, ``lfd-arena audit`` (summary, ``--detection``, ``--trajectory``,
``--export``), ``replay`` and ``recover`` (:class:`tests.recordings.fuzz_run.Checker`).
``pytest -s`` prints the figures (how many runs succeeded and failed with one line, the
slowest, the largest memory peak) when the whole corpus ran. A longer hypothesis-driven run
of the same checks is marked slow.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from recordings import RecordingError, open_recording
from tests.recordings import fuzz
from tests.recordings.factories import write_sample_run
from tests.recordings.fuzz_corpus import Case, build_corpus
from tests.recordings.fuzz_run import MEMORY_LIMIT, Checker, Figures, measured, one_parser, run_cli
from tests.recordings.fuzz_semantic import deterministic, rewrite

SEED = 34


def _real_recording() -> bytes:
    """A small real recording: one match, one round, two demonstrations (one modified),
    their decisions, evaluation episodes and statistics, in 6 zstd chunks of 2 KiB; its
    timestamps, host, pid, argv and versions made fixed, so that the corpus is the same
    bytes on every run."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.mcap"
        write_sample_run(path, matches=("m0",), rounds=1, demos=2, chunk_size=2048)
        return deterministic(path.read_bytes())


BASE = _real_recording()
CORPUS = build_corpus(BASE, SEED)


@pytest.fixture(scope="module")
def base() -> bytes:
    return BASE


@pytest.fixture(scope="module")
def corpus() -> list[Case]:
    return CORPUS


@pytest.fixture(scope="module")
def checker(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Checker]:
    figures = Figures()
    with one_parser():
        yield Checker(tmp_path_factory.mktemp("fuzz"), figures)
    if figures.cases == len(CORPUS):
        print(f"\nfuzz corpus (seed {SEED}): {figures.text()}")


def test_corpus_is_fixed_and_covers_every_record_kind(corpus: list[Case]) -> None:
    assert len(corpus) >= 500
    assert build_corpus(BASE, SEED) == corpus, "the corpus must depend on the seed alone"
    assert _real_recording() == BASE
    assert len({c.name for c in corpus}) == len(corpus), "case names must be unique"
    kinds = {
        "magic", "header", "metadata", "chunk", "message_index", "data_end", "schema",
        "channel", "message", "statistics", "chunk_index", "metadata_index",
        "summary_offset", "footer",
    }  # fmt: skip
    for kind in kinds:
        hits = [c for c in corpus if f" {kind} " in c.name]
        assert len(hits) >= 3, kind
    assert all(c.data != c.reference for c in corpus)
    families = {c.family for c in corpus}
    assert families == {"bytes", "length", "chunk", "semantic"}
    # recover's check bites: most cases leave messages intact before their damage
    ends = {ref: [end for end, _ in fuzz.messages(ref)] for ref in {c.reference for c in corpus}}
    with_intact = [c for c in corpus if ends[c.reference][0] <= c.damage_at]
    assert len(with_intact) >= 400, len(with_intact)


@pytest.mark.parametrize("index", range(len(CORPUS)), ids=lambda i: f"case{i:03d}")
def test_damaged_recording(corpus: list[Case], checker: Checker, index: int) -> None:
    case = corpus[index]
    problems = checker.check(case, existing=index % 2 == 1)
    assert not problems, f"{case.name}:\n" + "\n".join(problems)


FOUND = {
    "length: zstd frame content size 8589934592": ["audit"],
    "length: zstd frame without size, chunk says 8589934592": ["recover", "-o", "OUT"],
    "length: lz4 frame content size 8589934592": ["audit", "--detection"],
    "semantic: run config a list": ["audit", "--trajectory", "2"],
    "semantic: run config: memory redecide, count 1e999": ["audit", "--trajectory", "2"],
    "semantic: run config nested 100000 deep": ["audit"],
    "semantic: channel /demos renamed /decisions": ["audit", "--detection"],
    "semantic: modified step 10**6 inside a decision's partition [0, 10**12)": [
        *("replay", "--out", "OUT", "-q")
    ],
}
"""Corpus cases that showed a bug (fixed), with the command that showed it: before the fix
it allocated 8 GiB at once (the three frame sizes: the decompressors trusted the sizes in
the headers) or raised AttributeError, OverflowError, RecursionError or IndexError."""


@pytest.mark.parametrize("name", FOUND)
def test_found_by_the_corpus(corpus: list[Case], tmp_path: Path, name: str) -> None:
    (case,) = [c for c in corpus if c.name == name]
    src = tmp_path / "damaged.mcap"
    src.write_bytes(case.data)
    out = tmp_path / ("out.rrd" if "replay" in FOUND[name] else "out.mcap")
    argv = [arg.replace("OUT", str(out)) for arg in FOUND[name]]
    with one_parser():
        res, exc, _, peak = measured(lambda: run_cli([argv[0], str(src), *argv[1:]]), trace=True)
    assert exc is None, exc
    rc, _, err = res
    assert peak < MEMORY_LIMIT
    assert rc in (0, 2)
    if rc == 2:
        assert err.startswith("lfd-arena: error: ") and err.count("\n") == 1, err
    else:
        assert out.exists() and err == ""


def test_bounded_decompression_keeps_valid_chunks(base: bytes, tmp_path: Path) -> None:
    """The reader decompresses zstd, lz4 and uncompressed chunks in pieces: every message
    reads back as written."""
    expected = [m for _, m in fuzz.messages(base)]
    for compression in ("zstd", "lz4", ""):
        path = tmp_path / f"{compression or 'none'}.mcap"
        path.write_bytes(rewrite(base, compression=compression, chunk_size=1 << 20))
        with open_recording(path) as rec:
            assert len(list(rec.entries())) == len(expected)
        assert [m for _, m in fuzz.messages(path.read_bytes())] == expected


_PEAK_RSS = """
import atexit, os, runpy, sys

def peak():
    with open("/proc/self/status") as status:
        kib = next(line.split()[1] for line in status if line.startswith("VmHWM:"))
    with open(os.environ["LFD_ARENA_FUZZ_PEAK"], "w") as out:
        out.write(kib)

atexit.register(peak)
sys.argv = ["lfd-arena", *sys.argv[1:]]
runpy.run_module("harness.cli", run_name="__main__")
"""
"""``python -m harness.cli ARGV`` that writes its peak RSS (``VmHWM``, KiB: of this process
alone, reset by exec, unlike ``ru_maxrss``, which a child inherits from its parent) to the
file ``$LFD_ARENA_FUZZ_PEAK`` when it exits."""


def _entry_point(argv: list[str], cwd: Path) -> tuple[int, str, int]:
    """The ``lfd-arena`` command in a child process: (exit code, stderr, peak RSS in KiB)."""
    peak = cwd / "peak.txt"
    env = {**os.environ, "LFD_ARENA_FUZZ_PEAK": str(peak)}
    done = subprocess.run(
        [sys.executable, "-c", _PEAK_RSS, *argv],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        check=False,
    )
    return done.returncode, done.stderr, int(peak.read_text())


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux's /proc")
def test_entry_point_on_a_gigabyte_header(corpus: list[Case], tmp_path: Path) -> None:
    """The real command in its own process on a chunk whose zstd frame claims 8 GiB: one
    line, exit 2, no traceback, and no more memory than on the undamaged file."""
    (case,) = [c for c in corpus if c.name == "length: zstd frame content size 8589934592"]
    (tmp_path / "intact.mcap").write_bytes(case.reference)
    (tmp_path / "damaged.mcap").write_bytes(case.data)
    rc, err, intact_rss = _entry_point(["audit", "intact.mcap"], tmp_path)
    assert rc == 0, err
    rc, err, rss = _entry_point(["audit", "damaged.mcap"], tmp_path)
    assert rc == 2 and err.startswith("lfd-arena: error: damaged.mcap: corrupt recording"), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert rss < intact_rss + (64 << 10), (rss, intact_rss)


# -- the longer run -----------------------------------------------------------------------

_OPS = ("flip", "delete", "insert", "cut", "u64", "u32")


@st.composite
def damaged(draw: st.DrawFn, references: dict[str, bytes]) -> Case:
    """One to three mutations of a record of one of the references (zstd, lz4, unchunked),
    or of a record inside a chunk with the chunk rebuilt around it (valid CRC)."""
    variant = draw(st.sampled_from(sorted(references)))
    ref = data = references[variant]
    steps = []
    for _ in range(draw(st.integers(1, 3))):
        spans = fuzz.layout(data)
        span = spans[draw(st.integers(0, len(spans) - 1))]
        if span.kind == "chunk" and draw(st.booleans()):
            raw = fuzz.payload(fuzz.read_chunk(data, span))
            raw = _mutate(draw, raw, fuzz.layout(raw, inner=True))
            data = fuzz.with_chunk(data, span, raw=raw)
            steps.append(f"inside {span.kind} at {span.start}")
        else:
            data = _mutate(draw, data, [span])
            steps.append(f"{span.kind} at {span.start}")
        if data == ref or len(data) < 8:
            break
    return Case(f"hypothesis: {variant}: " + ", ".join(steps), "hypothesis", data, ref)


def _mutate(draw: st.DrawFn, data: bytes, spans: list[fuzz.Span]) -> bytes:
    if not spans or not data:
        return data + b"\x00"
    span = spans[draw(st.integers(0, len(spans) - 1))]
    at = draw(st.integers(span.start, max(span.start, min(span.end, len(data)) - 1)))
    op = draw(st.sampled_from(_OPS))
    if op == "flip":
        return fuzz.flip(data, at, draw(st.integers(1, 255)))
    if op == "delete":
        return fuzz.delete(data, at, draw(st.integers(1, 32)))
    if op == "insert":
        return fuzz.insert(data, at, draw(st.binary(min_size=1, max_size=32)))
    if op == "cut":
        return data[:at]
    fmt, size = ("<Q", 8) if op == "u64" else ("<I", 4)
    if at + size > len(data):
        return data[:at]
    value = draw(st.sampled_from([0, 1, 2**31, 2 ** (8 * size) - 1, len(data) + 1]))
    return fuzz.put(data, at, fmt, value)


@pytest.mark.slow
def test_hypothesis_damage(base: bytes, tmp_path_factory: pytest.TempPathFactory) -> None:
    references = {
        "zstd": base,
        "lz4": rewrite(base, compression="lz4"),
        "unchunked": rewrite(base, chunked=False),
    }
    checker = Checker(tmp_path_factory.mktemp("hypothesis"), Figures())

    @settings(
        max_examples=1500,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(case=damaged(references), existing=st.booleans())
    def run(case: Case, existing: bool) -> None:
        problems = checker.check(case, existing=existing)
        assert not problems, f"{case.name}:\n" + "\n".join(problems)

    with one_parser():
        run()
    assert checker.figures.cases >= 1500


def test_open_recording_names_the_file_on_bad_chunks(corpus: list[Case], tmp_path: Path) -> None:
    """The three decompression errors the bounded decompressor adds are one line naming the
    file, like every other corrupt chunk."""
    needles = {
        "length: zstd frame content size 8589934592": "not valid zstd data",
        "length: zstd frame without size, chunk says 8589934592": "not the 8589934592 bytes",
        "length: lz4 frame content size 8589934592": "not valid lz4 data",
        "compression 'brotli'": "unsupported 'brotli'",
    }
    for end, needle in needles.items():
        (case,) = [c for c in corpus if c.name.endswith(end) and "lz4 chunk" not in c.name]
        first_chunk = next(s for s in fuzz.layout(case.reference) if s.kind == "chunk")
        path = tmp_path / "bad.mcap"
        path.write_bytes(case.data)
        with pytest.raises(RecordingError, match=needle) as info:
            open_recording(path)
        assert str(info.value).startswith(
            f"{path}: corrupt recording near byte {first_chunk.start}"
        )
        assert "\n" not in str(info.value)
