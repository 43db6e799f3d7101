"""What ``lfd-arena audit``, ``recover`` and ``replay`` do, as plain functions of their
options (the harness's command line, :mod:`harness.cli`, parses them and calls these).

Each prints its result and returns an exit code; user mistakes raise
:class:`RecordingError` (a ``ValueError``), which ``lfd-arena`` prints as one line and turns
into exit code 2.
"""

from __future__ import annotations

import os
from pathlib import Path

from recordings import audit
from recordings.errors import RecordingError
from recordings.reader import open_recording
from recordings.recovery import recover
from recordings.replay import write_replay

__all__ = ["audit_command", "recover_command", "replay_command"]


def audit_command(
    recording: str | os.PathLike[str],
    *,
    trajectory: int | None = None,
    detection: bool = False,
    export: str | None = None,
    round: int | None = None,
    match: str | None = None,
    learner: str = "",
    overwrite: bool = False,
) -> int:
    """Summarize ``recording``, or tell the story of demonstration ``trajectory``, or score
    the learner's detection of modified partitions, or export its decisions to ``export``;
    ``learner`` selects a sweep variant's recorded decisions instead of the refereed ones."""
    filtered = round is not None or match is not None or bool(learner)
    selected = trajectory is not None or detection or export is not None
    if filtered and not selected:
        raise RecordingError(
            "--round, --match and --learner need --trajectory, --detection or --export"
        )
    if overwrite and export is None:
        raise RecordingError("--overwrite needs --export")
    with open_recording(recording) as rec:
        if trajectory is not None:
            text = audit.trajectory_story(
                rec, trajectory, round=round, match=match, learner=learner
            )
        elif detection:
            text = audit.detection(rec, match=match, round=round, learner=learner).text()
        elif export is not None:
            n = audit.export_decisions(
                rec, export, overwrite=overwrite, match=match, round=round, learner=learner
            )
            text = f"wrote {n} decisions to {export}"
        else:
            text = audit.summary_text(rec)
    print(text)
    return 0


def recover_command(
    damaged: str | os.PathLike[str], output: str | os.PathLike[str], *, overwrite: bool = False
) -> int:
    """Copy every complete chunk of the truncated or damaged ``damaged`` into ``output``."""
    report = recover(damaged, output, overwrite=overwrite)
    print(report.text())
    return 0


def replay_command(
    recording: str | os.PathLike[str],
    *,
    out: str | os.PathLike[str] | None = None,
    spawn: bool = False,
    match: str | None = None,
    all_matches: bool = False,
    round: int | None = None,
    trajectory: int | None = None,
    quiet: bool = False,
    overwrite: bool = False,
) -> int:
    """Write the Rerun recording of ``recording`` to ``out`` (default: ``RUN.rrd`` next to it):
    every match's series and the paths of ``match`` (default: the first match to play a
    round), or of every match with ``all_matches``."""
    if match is not None and all_matches:
        raise RecordingError("--match and --all exclude each other: give one of them")
    src = Path(recording)
    dst = Path(out) if out is not None else src.with_suffix(".rrd")
    if dst.exists() and not overwrite:
        raise RecordingError(f"{dst}: already exists (use --overwrite to replace it)")
    result = write_replay(
        src,
        dst,
        match=match,
        all_matches=all_matches,
        round=round,
        trajectory=trajectory,
        progress=not quiet,
        spawn=spawn,
    )
    if not quiet:
        print(result.text())
    return 0
