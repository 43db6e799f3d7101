"""Actors killed mid-tournament on a real local Ray instance: their worker processes get
SIGKILL. The tournament completes with the results and the recorded records of an
unfaulted run, nothing missing and nothing twice."""

from __future__ import annotations

import os
import signal

import pytest

from harness.tournament.run import run_tournament
from tests.reliability.faults import assert_same_run, fast_config, ray_processes, run_killing


def test_evaluator_killed_mid_evaluation(baseline, tmp_path):
    """Ray restarts the evaluator (max_restarts) and retries the evaluation it was running."""
    res = run_killing("EvaluatorActor.evaluate", tmp_path)
    assert_same_run(res, tmp_path / "tournament.mcap", baseline["results"], baseline["recorded"])
    assert res.run is not None
    assert res.run.actor_faults_recovered == 0  # Ray itself restarted it and retried the task


@pytest.mark.parametrize("actor", ["LearnerActor", "ExpertActor"])
def test_match_actor_killed_mid_match(actor, baseline, tmp_path):
    """Right after the first completed round every slot is in use by a match with rounds
    left, so killing one expert or learner process (idle or in a task) always hits a
    running match: it moves to new actors that re-learn its completed rounds."""
    killed = []

    def kill_one(match, rnd):
        if not killed:
            procs = ray_processes(actor)
            assert procs, f"no ray::{actor} process"
            os.kill(procs[0].pid, signal.SIGKILL)
            killed.append(procs[0].info["cmdline"][0])

    res = run_tournament(fast_config(), progress=False, out_dir=tmp_path, on_round=kill_one)
    assert killed
    assert res.run is not None and res.run.actor_faults_recovered >= 1
    assert_same_run(res, tmp_path / "tournament.mcap", baseline["results"], baseline["recorded"])


def test_learner_killed_mid_play(baseline, tmp_path):
    """Killed while it runs Algorithm 1 (the process titled ``ray::LearnerActor.play``)."""
    res = run_killing("LearnerActor.play", tmp_path)
    assert_same_run(res, tmp_path / "tournament.mcap", baseline["results"], baseline["recorded"])
