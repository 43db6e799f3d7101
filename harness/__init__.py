"""The lfd-arena harness and its Python API: configure and run tournaments and sweeps.

The names below are imported on first use (``from harness import run_tournament``), so
importing :mod:`harness` (and starting the CLI) stays fast:

- :class:`TournamentConfig`, :func:`run_tournament` returning :class:`TournamentResults`
  (``results.json`` read back by :func:`load_results`);
- :class:`SweepConfig`, :func:`run_sweep` returning :class:`SweepResults`
  (``sweep.json`` read back by :func:`load_sweep`);
- :func:`open_recording`, the reader of a run's MCAP recording.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from harness.sweep.config import SweepConfig
    from harness.sweep.results import SweepResults, load_sweep
    from harness.sweep.run import run_sweep
    from harness.tournament.config import TournamentConfig
    from harness.tournament.records import TournamentResults, load_results
    from harness.tournament.run import run_tournament
    from recordings.reader import open_recording

_EXPORTS = {
    "TournamentConfig": "harness.tournament.config",
    "run_tournament": "harness.tournament.run",
    "TournamentResults": "harness.tournament.records",
    "load_results": "harness.tournament.records",
    "SweepConfig": "harness.sweep.config",
    "run_sweep": "harness.sweep.run",
    "SweepResults": "harness.sweep.results",
    "load_sweep": "harness.sweep.results",
    "open_recording": "recordings.reader",
}

__all__ = [
    "SweepConfig",
    "SweepResults",
    "TournamentConfig",
    "TournamentResults",
    "load_results",
    "load_sweep",
    "open_recording",
    "run_sweep",
    "run_tournament",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'harness' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
