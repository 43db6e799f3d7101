"""Two tournaments started at once in the same --out never write into each other's run."""

import json
import os
import subprocess
import sys

from recordings.reader import open_recording

CLI = [sys.executable, "-m", "harness.cli", "tournament", "--fast", "--rounds", "1", "-q"]
ENV = {**os.environ, "RERUN_ANALYTICS": "false"}


def _start(*extra):
    return subprocess.Popen(
        [*CLI, *map(str, extra)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV
    )


def test_two_runs_at_once_get_their_own_directories(tmp_path):
    """Without --run-id the id is the start time: two runs started in the same second
    claim distinct directories, each a complete run of its own."""
    procs = [_start("--out", tmp_path), _start("--out", tmp_path)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-2000:] for o in outs]
    runs = sorted(d for d in tmp_path.iterdir() if d.is_dir())
    assert len(runs) == 2
    for run in runs:
        res = json.loads((run / "results.json").read_text())
        with open_recording(run / "tournament.mcap") as rec:
            starts = [e.match for e in rec.match_events() if e.event == "start"]
        # one start event per match: no other run's messages in this recording
        assert sorted(starts) == sorted(m["match"] for m in res["matches"])
        assert not (run / ".lfd-arena.lock").exists()


def test_a_run_directory_in_use_is_refused(tmp_path):
    """The same --run-id twice at once: one run completes, the other is refused with one
    line and exit code 2 and leaves the first run's files alone."""
    procs = [
        _start("--out", tmp_path, "--run-id", "same"),
        _start("--out", tmp_path, "--run-id", "same"),
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    codes = sorted(p.returncode for p in procs)
    refused = [o[1] for p, o in zip(procs, outs, strict=True) if p.returncode == 2]
    # (had the second started after the first finished, it would be refused too: the
    # directory then holds a completed run)
    assert codes == [0, 2], [o[1][-2000:] for o in outs]
    lines = [ln for ln in refused[0].splitlines() if ln.strip()]
    assert lines[-1].startswith("lfd-arena: error:")
    assert "in use by another lfd-arena run" in lines[-1] or "already holds a run" in lines[-1]
    assert "Traceback" not in refused[0]
    res = json.loads((tmp_path / "same" / "results.json").read_text())
    with open_recording(tmp_path / "same" / "tournament.mcap") as rec:
        starts = [e.match for e in rec.match_events() if e.event == "start"]
    assert sorted(starts) == sorted(m["match"] for m in res["matches"])
