"""``kill -9`` of a running ``lfd-arena tournament``, then ``lfd-arena recover`` and
``lfd-arena tournament --resume``: the resumed run's results and recording equal those of
an uninterrupted run, with no round recorded twice."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

from harness.cli import main
from recordings.reader import open_recording
from tests.reliability.faults import FAST_ARGV, assert_same_run

CLI = [sys.executable, "-m", "harness.cli"]


def _start(out, run_id, log):
    return subprocess.Popen(
        [
            *CLI,
            *FAST_ARGV,
            "--out",
            str(out),
            "--run-id",
            run_id,
        ],
        stdout=subprocess.DEVNULL,
        stderr=log,
        start_new_session=True,
        env={**os.environ, "RERUN_ANALYTICS": "false"},
    )


def _rounds_done(log_path) -> int:
    text = log_path.read_text(errors="replace")
    done = [int(m.group(1)) for m in re.finditer(r"(\d+)/15 \[", text)]
    return max(done, default=0)


def test_kill9_then_recover_and_resume(baseline, tmp_path, capsys):
    log_path = tmp_path / "stderr.txt"
    with open(log_path, "w") as log:
        proc = _start(tmp_path, "run", log)
        try:
            deadline = time.monotonic() + 600
            while (
                _rounds_done(log_path) < 4 and proc.poll() is None and time.monotonic() < deadline
            ):
                time.sleep(0.2)
            assert proc.poll() is None, "the tournament ended before it could be killed"
            assert _rounds_done(log_path) >= 4
        finally:
            # SIGKILL the CLI and everything it started (its local Ray instance)
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)
    run = tmp_path / "run"
    assert not (run / "results.json").exists()

    # recover keeps every complete chunk: the rounds finished before the kill are there
    fixed = tmp_path / "fixed.mcap"
    assert main(["recover", str(run / "tournament.mcap"), "-o", str(fixed)]) == 0
    with open_recording(fixed) as rec:
        assert len(list(rec.rounds())) >= 4

    assert main(["tournament", "--resume", str(run), "-q"]) == 0
    capsys.readouterr()
    res = json.loads((run / "results.json").read_text())
    assert res["resumed_rounds"] >= 4
    assert_same_run(res, run / "tournament.mcap", baseline["results"], baseline["recorded"])
    assert not (run / "tournament.interrupted.mcap").exists()

    # a completed run cannot be resumed, a run directory must exist, flags do not mix
    assert main(["tournament", "--resume", str(run), "-q"]) == 2
    assert main(["tournament", "--resume", str(tmp_path / "nope"), "-q"]) == 2
    assert main(["tournament", "--resume", str(run), "--rounds", "5", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("lfd-arena: error:") for line in err)
    assert "completed run" in err[0] and "not a run directory" in err[1] and "--rounds" in err[2]
