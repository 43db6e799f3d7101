"""Replay a recording in the Rerun viewer: :func:`replay_to_rrd`, ``RUN.mcap`` -> ``RUN.rrd``.

The replay reads nothing but the MCAP file (plus the environment's fixed geometry from
:mod:`components.env`), so a run can be inspected offline long after it ran. What the
viewer shows, the entity paths, the colors and the markers are described in the section
"Replay in Rerun" of ``recordings/README.md``.

By default a replay holds an overview of every match (its per-round time series and round
outcomes: cheap) and the paths of one match, the first to play a round
(:mod:`recordings.replay_collect` reads it all in one pass); ``match`` picks another,
``all_matches`` draws every match's paths (on a default tournament about 3 MB a match, 90x
the default replay's size). The blueprint shows one match at a time, a tab each, and a tab
of every match's series (:mod:`recordings.replay_overview`).

Everything is logged in bulk: the demonstrations, partitions, verdict markers, modified
steps and evaluation episodes of a round are a few batched entities, one call each, and
each time series and decision log of a drawn match is one ``send_columns`` call, each series
of every match one entity with an instance per match. The chunk count
then grows with the rounds, not with the partitions (a per-partition ``log`` cost a chunk
each: 43,423 for the default tournament, more than ``rerun rrd verify`` can index).

Rerun is imported lazily: the rest of the package works without it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import uuid
from collections import defaultdict
from pathlib import Path
from typing import Any

from recordings._io import atomic_path
from recordings.errors import RecordingError
from recordings.replay_collect import ReplayData, RoundSummary, Selection, collect
from recordings.replay_overview import (
    blueprint,
    send_every_match,
    send_match_log,
    send_match_scalars,
)
from recordings.replay_rounds import ReplayRound, match_parts
from recordings.replay_scene import Replayer

__all__ = [
    "APPLICATION_ID",
    "ReplayResult",
    "recording_id_for",
    "replay_to_rrd",
    "viewer_command",
    "write_replay",
]

APPLICATION_ID = "lfd-arena"
"""Rerun application id of every replay."""

PROGRESS_MIN_RECORDS = 200
"""A progress bar is shown from this many demonstrations plus evaluation episodes on."""


def _import_rerun() -> Any:
    try:
        import rerun as rr
        import rerun.blueprint  # a submodule: make sure it imports too
    except ImportError as exc:
        raise RecordingError(
            f"replay needs the rerun-sdk package (pip install rerun-sdk): {exc}"
        ) from None
    return rr


def recording_id_for(rec: Any) -> str:
    """A recording id derived from the run, not from chance: a UUID (version 5) of the file's
    ``lfd_arena.format`` and ``lfd_arena.run`` metadata and its message counts. Replaying the
    same run twice gives the same id; a copied or moved file keeps it."""
    from recordings.writer import FORMAT_METADATA, RUN_METADATA

    meta = rec.metadata()
    key = json.dumps(
        {
            "format": meta.get(FORMAT_METADATA, {}),
            "run": meta.get(RUN_METADATA, {}),
            "messages": rec.message_counts(),
            "library": rec.library,
        },
        sort_keys=True,
    )
    if not meta.get(FORMAT_METADATA) and not meta.get(RUN_METADATA):
        key += str(Path(rec.path).resolve())  # no run identity in the file: use where it is
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "lfd-arena:" + key))


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_command(path: Path) -> list[str]:
    """The native viewer on ``path``; its server listens on 127.0.0.1 only (Rerun's default
    bind address is 0.0.0.0)."""
    exe = shutil.which("rerun")
    cmd = [exe] if exe else [sys.executable, "-m", "rerun_cli"]
    return [*cmd, "--bind", "127.0.0.1", str(path)]


def _spawn_viewer(path: Path) -> None:
    subprocess.Popen(  # detached: the replay never waits for the viewer
        viewer_command(path),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


@dataclasses.dataclass(frozen=True)
class ReplayResult:
    """What :func:`write_replay` wrote: the file, the matches drawn with their paths and every
    match of the recording (write order)."""

    path: Path
    shown: list[str]
    matches: list[str]

    def text(self) -> str:
        """``wrote FILE (2.9 MB): ...``, one line for the command to print."""
        size = self.path.stat().st_size / 1e6
        n = len(self.matches)
        if len(self.shown) == 1 and n > 1:
            what = (
                f"paths of match {self.shown[0]} (1 of {n}: --match M for another, "
                "--all for every one)"
            )
        elif len(self.shown) == 1:
            what = f"paths of match {self.shown[0] or '-'}"
        else:
            what = f"paths of {len(self.shown)} of {n} matches"
        return f"wrote {self.path} ({size:.1f} MB): {what}; open it with `rerun {self.path}`"


def replay_to_rrd(
    mcap_path: str | os.PathLike[str],
    rrd_path: str | os.PathLike[str] | None = None,
    *,
    match: str | None = None,
    all_matches: bool = False,
    round: int | None = None,
    trajectory: int | None = None,
    progress: bool = True,
    spawn: bool = False,
) -> Path:
    """:func:`write_replay`'s file (its arguments are the same)."""
    return write_replay(
        mcap_path,
        rrd_path,
        match=match,
        all_matches=all_matches,
        round=round,
        trajectory=trajectory,
        progress=progress,
        spawn=spawn,
    ).path


def write_replay(
    mcap_path: str | os.PathLike[str],
    rrd_path: str | os.PathLike[str] | None = None,
    *,
    match: str | None = None,
    all_matches: bool = False,
    round: int | None = None,
    trajectory: int | None = None,
    progress: bool = True,
    spawn: bool = False,
) -> ReplayResult:
    """Write the Rerun recording of ``mcap_path`` (default: ``RUN.rrd`` next to ``RUN.mcap``).

    The paths drawn are those of ``match``, of every match with ``all_matches``, else of the
    first match to play a round (see :mod:`recordings.replay_collect`); every match's
    per-round series and outcomes are written in any case. ``round`` and ``trajectory`` (a
    demonstration id) narrow everything; ``None`` means all. The output is written to a
    temporary file in the same directory and renamed at the end, so it is never half-written;
    an existing ``rrd_path`` is replaced (the ``lfd-arena replay`` command refuses that
    without ``--overwrite``). ``progress`` shows a tqdm bar on large recordings. ``spawn=True``
    then opens the file in the native viewer, detached; without a display
    (``DISPLAY``/``WAYLAND_DISPLAY``) it raises ``RecordingError`` before doing anything.
    Returns the path written and the matches drawn.

    Raises :class:`RecordingError` (a ``ValueError``, one line) for a bad recording, a match
    it does not hold, a selection with nothing in it, or a missing rerun-sdk.
    """
    sel = Selection(match=match, round=round, trajectory=trajectory, all_matches=all_matches)
    src = Path(mcap_path)
    dst = Path(rrd_path) if rrd_path is not None else src.with_suffix(".rrd")
    _check_paths(src, dst, spawn)
    rr = _import_rerun()
    from recordings.reader import open_recording

    with open_recording(src) as rec:
        data = collect(rec, sel)
        if not data.rounds and (sel.match is not None or not data.summaries):
            what = sel.describe()
            raise RecordingError(
                f"{src}: nothing to replay"
                + (f" for {what}" if what else ": no demonstrations, decisions, rounds or episodes")
            )
        rec_id = recording_id_for(rec)
    if not dst.parent.is_dir():
        raise RecordingError(f"{dst}: directory {dst.parent} does not exist")
    with atomic_path(dst, overwrite=True, suffix=".partial") as tmp:
        _write(rr, tmp, data, rec_id, src, progress)
    if spawn:
        _spawn_viewer(dst)
    return ReplayResult(path=dst, shown=data.shown, matches=list(data.matches))


def _check_paths(src: Path, dst: Path, spawn: bool) -> None:
    if spawn and not _has_display():
        raise RecordingError(
            "cannot spawn the Rerun viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"open {dst} elsewhere or serve it with `rerun --serve-web {dst}`"
        )
    if dst.suffix != ".rrd":
        raise RecordingError(f"{dst}: the output must end in .rrd")
    if src.exists() and dst.exists() and src.resolve() == dst.resolve():
        raise RecordingError(f"{dst}: the output would replace the recording itself")
    if dst.is_dir():
        raise RecordingError(f"{dst}: is a directory")


def _write(rr: Any, tmp: Path, data: ReplayData, rec_id: str, src: Path, progress: bool) -> None:
    from tqdm import tqdm

    stream = rr.RecordingStream(APPLICATION_ID, recording_id=rec_id, send_properties=True)
    stream.set_log_time_enabled(False)  # only our timelines: `round` and `step`
    stream.set_log_tick_enabled(False)
    stream.save(tmp)
    parts = match_parts([m for m, _ in data.summaries] + list(data.shown))
    total = data.n_records
    with stream:
        stream.send_recording_name(src.name)
        stream.send_blueprint(blueprint(rr, parts, data.shown), make_active=True, make_default=True)
        rep = Replayer(rr, stream, parts)
        rep.landing_area([d.seed for r in data.rounds.values() for d in r.demos])
        with tqdm(
            total=total,
            desc=f"replay {src.name}",
            unit="rec",
            disable=not progress or total < PROGRESS_MIN_RECORDS,
            file=sys.stderr,
            leave=False,
        ) as bar:
            for m, rnds in _by_match(data.rounds).items():
                bases = [f"match/{parts[m]}/round/{rnd.round}" for rnd in rnds]
                for rnd, base in zip(rnds, bases, strict=True):
                    rep.round_geometry(rnd, base)
                    rep.episodes(rnd, base)
                    bar.update(rnd.n_records)
                rep.clear_earlier(rnds, bases)
        _overview(rr, stream, data, parts)
        stream.flush()
    del stream


def _overview(rr: Any, stream: Any, data: ReplayData, parts: dict[str, str]) -> None:
    """The shown matches' series and logs, then every match's series and outcomes."""
    by_match: defaultdict[str, list[RoundSummary]] = defaultdict(list)
    for (m, _r), summary in data.summaries.items():
        by_match[m].append(summary)
    drawn = _by_match(data.rounds)
    for m in data.shown:
        stream.log(f"match/{parts[m]}", rr.AnyValues(match=m), static=True)
        send_match_scalars(rr, stream, by_match[m], parts[m])
        send_match_log(rr, stream, parts[m], by_match[m], drawn.get(m, []))
    send_every_match(rr, stream, {m: by_match[m] for m in sorted(by_match)})


def _by_match(rounds: dict[tuple[str, int], ReplayRound]) -> dict[str, list[ReplayRound]]:
    """The rounds of each match, in round order (``rounds`` is sorted)."""
    out: defaultdict[str, list[ReplayRound]] = defaultdict(list)
    for (m, _r), rnd in rounds.items():
        out[m].append(rnd)
    return dict(out)
