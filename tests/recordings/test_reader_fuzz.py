"""Fuzz: random or damaged input either reads or raises RecordingError; it never hangs."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from recordings import RecordingError, open_recording, recover
from tests.recordings.factories import write_sample_run
from tests.recordings.fuzz_run import time_limit

MAGIC = b"\x89MCAP0\r\n"
FUZZ = settings(
    max_examples=60,
    deadline=2000,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)


@pytest.fixture(scope="module")
def workdir():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@pytest.fixture(scope="module")
def real(workdir) -> bytes:
    run = write_sample_run(
        workdir / "real.mcap", matches=("m0",), rounds=1, demos=2, chunk_size=2048
    )
    return run.path.read_bytes()


def _read_everything(path: Path) -> None:
    with time_limit(5):  # fails (CaseTimeout) rather than hangs
        try:
            with open_recording(path) as rec:
                rec.summary()
                rec.metadata()
                rec.run_config()
                for _ in rec.entries():
                    pass
        except RecordingError as exc:
            assert "\n" not in str(exc)
        try:
            recover(path, path.with_suffix(".fixed"), overwrite=True)
        except RecordingError as exc:
            assert "\n" not in str(exc)


@FUZZ
@given(prefix=st.sampled_from([b"", MAGIC, MAGIC + b"\x01"]), body=st.binary(max_size=3000))
def test_random_bytes(workdir, prefix, body):
    p = workdir / "random.mcap"
    p.write_bytes(prefix + body)
    _read_everything(p)


@FUZZ
@given(data=st.data())
def test_truncated_real_file(workdir, real, data):
    cut = data.draw(st.integers(0, len(real)))
    p = workdir / "truncated.mcap"
    p.write_bytes(real[:cut])
    _read_everything(p)


@FUZZ
@given(data=st.data())
def test_damaged_real_file(workdir, real, data):
    buf = bytearray(real)
    for _ in range(data.draw(st.integers(1, 4))):
        pos = data.draw(st.integers(0, len(buf) - 1))
        buf[pos] ^= data.draw(st.integers(1, 255))
    if data.draw(st.booleans()):
        at = data.draw(st.integers(0, len(buf)))
        buf[at:at] = data.draw(st.binary(min_size=1, max_size=64))
    p = workdir / "damaged.mcap"
    p.write_bytes(bytes(buf))
    _read_everything(p)
