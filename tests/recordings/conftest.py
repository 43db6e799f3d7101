"""Fixtures for recordings tests; the factories live in ``rec_factories``."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for any pytest import mode

from rec_factories import SampleRun, write_sample_run


@pytest.fixture
def sample_run(tmp_path: Path) -> Callable[..., SampleRun]:
    def make(name: str = "run.mcap", **kw: Any) -> SampleRun:
        return write_sample_run(tmp_path / name, **kw)

    return make
