"""Actors killed mid-tournament on a real local Ray instance: their worker processes get
SIGKILL while they run a task. The tournament completes with the results and the recorded
records of an unfaulted run, nothing missing and nothing twice."""

from __future__ import annotations

import pytest
from faults import Killer, comparable, fast_config, recorded

from harness.tournament import run_tournament


@pytest.mark.parametrize("title", [
    "EvaluatorActor.evaluate",  # restarted by Ray (max_restarts), its task retried
    "LearnerActor.play",        # the match moves to new actors that re-learn its rounds
    "ExpertActor.batch",
])
def test_actor_killed_mid_task(title, baseline, tmp_path):
    killer = Killer(title)
    killer.start()
    try:
        res = run_tournament(fast_config(), progress=False, out_dir=tmp_path)
    finally:
        killer.stop()
    assert killer.killed, f"no ray::{title} process was seen to kill"
    assert comparable(res) == comparable(baseline["results"])
    got = recorded(tmp_path / "tournament.mcap")
    for key, want in baseline["recorded"].items():
        assert got[key] == want, key
    if not title.startswith("Evaluator"):
        assert res["actor_faults_recovered"] >= 1
    else:
        assert res["actor_faults_recovered"] == 0  # Ray itself restarted it and retried the task
