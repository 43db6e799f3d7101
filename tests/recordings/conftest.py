"""Fixtures for recordings tests; the factories live in :mod:`tests.recordings.factories`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tests.recordings.factories import SampleRun, write_sample_run


@pytest.fixture
def sample_run(tmp_path: Path) -> Callable[..., SampleRun]:
    def make(name: str = "run.mcap", **kw: Any) -> SampleRun:
        return write_sample_run(tmp_path / name, **kw)

    return make
