"""The ``repair`` sweep variant on a real local Ray instance: its detection rows count the
recorded ground truth, it is never given the modifications, and ``--resume`` decides its
partitions again from the recorded T_C exactly as the learner actor did."""

from __future__ import annotations

import json

import pytest

from harness.sweep import SweepConfig, run_sweep

LEARNERS = ("no-defence", "repair", "oracle")


@pytest.fixture(scope="module")
def swept(ray_session, tmp_path_factory):
    out = tmp_path_factory.mktemp("repair")
    cfg = SweepConfig.fast(
        out=str(out),
        seeds=(0, 1),
        n_trajectories=12,
        n_eval=3,
        learners=LEARNERS,
        cost_attacks=(),
        locality="partition",
    )
    return cfg, out, run_sweep(cfg, progress=False)


def _without_seconds(rows):
    return [json.dumps({k: v for k, v in r.items() if k != "seconds"}) for r in rows]


def test_repair_detection_counts_the_ground_truth(swept):
    cfg, _, doc = swept
    n = cfg.actor_config().learner.n_partitions
    rows = [r for r in doc["detection"] if r["learner"] == "repair"]
    assert {r["sigma"] for r in rows} == set(cfg.sigmas)
    for r in rows:
        k = round(r["sigma"] * cfg.n_trajectories) * len(cfg.seeds)
        assert r["modified"] == k and r["clean_of_modified"] == k * (n - 1)
        assert r["tp"] + r["fn"] == r["modified"] and r["tp"] + r["fp"] == r["rejected"]
    assert any(p["learner"] == "repair" for p in doc["points"])
    pairs = {(r["sigma"], r["a"], r["b"]) for r in doc["paired"]}
    assert (0.54, "repair", "no-defence") in pairs


def test_resume_decides_repair_again_from_the_recorded_trusted_set(swept, tmp_path):
    """A sweep whose every point is recorded but whose outputs are missing resumes without
    running a point: the repair variant's decisions (hence its detection rows) come from
    the recording's demonstrations and T_C, and equal those of the uninterrupted run."""
    _, out, doc = swept
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "sweep.mcap").write_bytes((out / "sweep.mcap").read_bytes())
    again = run_sweep(None, progress=False, resume=copy)
    assert _without_seconds(again["detection"]) == _without_seconds(doc["detection"])
    assert _without_seconds(again["points"]) == _without_seconds(doc["points"])
