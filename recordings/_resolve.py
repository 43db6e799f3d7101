"""How a :class:`~recordings.reader.Recording` turns the references of format version 2
(:mod:`recordings.delta`) back into the trajectories they stand for."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable

from components.types import Trajectory
from recordings.delta import TrajectoryRef, resolve
from recordings.errors import RecordingError
from recordings.records import Entry

__all__ = ["References"]


class References:
    """The recording's clean trajectories by (match, id), built on the first reference met
    from one pass over ``/pool/clean`` in write order (a reference always follows what it
    references), then kept: each distinct trajectory is held once."""

    def __init__(self, pool_entries: Callable[[], Iterable[Entry]], where: str) -> None:
        self._pool_entries = pool_entries
        self._where = where
        self._index: dict[tuple[str, int], Trajectory] | None = None

    def _build(self) -> dict[tuple[str, int], Trajectory]:
        index: dict[tuple[str, int], Trajectory] = {}
        for entry in self._pool_entries():
            record = entry.record
            if isinstance(record, TrajectoryRef):
                record = self._resolve(entry, record, index)
            if isinstance(record, Trajectory):
                index.setdefault((entry.match, record.id), record)
        return index

    def _resolve(
        self, entry: Entry, ref: TrajectoryRef, index: dict[tuple[str, int], Trajectory]
    ) -> Trajectory:
        where = f"{self._where}: message {entry.sequence} on {entry.topic}"
        base = index.get((ref.ref_match, ref.id))
        if base is None:
            raise RecordingError(
                f"{where} references trajectory {ref.id} of match {ref.ref_match!r}, "
                "which the recording's /pool/clean does not hold before it"
            )
        try:
            return resolve(base, ref)
        except ValueError as exc:
            raise RecordingError(f"{where}: corrupt reference: {exc}") from None

    def entry(self, entry: Entry) -> Entry:
        """``entry`` with its reference resolved (unchanged when it holds none)."""
        record = entry.record
        if not isinstance(record, TrajectoryRef):
            return entry
        if self._index is None:
            self._index = self._build()
        return dataclasses.replace(entry, record=self._resolve(entry, record, self._index))
