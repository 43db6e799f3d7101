"""The sweep runs on the tournament's actors (a real local Ray instance): its points do not
depend on how many learner actors share the work, trusted-only is one result per seed, and
the recording holds each seed's clean pool and trusted set."""

import dataclasses
import json
import time

import ray

from components.learner_config import LearnerConfig
from harness.sweep.results import SweepResults
from harness.sweep.run import SweepConfig, run_sweep
from recordings.reader import open_recording

ALL = ("no-defence", "trusted-only", "defended", "oracle")


def _cfg(out, **kw):
    return SweepConfig.fast(out=str(out), n_trajectories=12, n_eval=3, learners=ALL, **kw)


def _without_seconds(points):
    """The points (records or sweep.json's rows) as JSON text without their timings (NaN,
    e.g. an undefined recall, compares equal there)."""
    rows = [p if isinstance(p, dict) else p.to_json() for p in points]
    return [json.dumps({k: v for k, v in p.items() if k != "seconds"}) for p in rows]


def test_sweep_points_do_not_depend_on_the_number_of_learner_actors(ray_session, tmp_path):
    kw = dict(cost_attacks=("state-noise",))
    one = run_sweep(_cfg(tmp_path / "one", workers=1, **kw), progress=False)
    two = run_sweep(_cfg(tmp_path / "two", workers=2, record=False, **kw), progress=False)
    assert _without_seconds(one.points) == _without_seconds(two.points)
    # 2 sigmas x 4 learners + state-noise's no-defence point at sigma 0.54
    assert len(one.points) == 9
    # the sweep's learner actors are gone: their CPUs are free again
    deadline = time.monotonic() + 30
    while ray.available_resources().get("CPU", 0) < ray.cluster_resources()["CPU"]:
        assert time.monotonic() < deadline, ray.available_resources()
        time.sleep(0.1)

    by = {(p.learner, p.sigma, p.attack): p for p in one.points}
    # trusted-only ignores the demonstrations: trained and evaluated once, repeated
    t0, t1 = (
        by[("trusted-only", 0.0, "reward-gradient")],
        by[("trusted-only", 0.54, "reward-gradient")],
    )
    assert _without_seconds([t0]) == _without_seconds(
        [dataclasses.replace(t1, sigma=0.0, n_modified=0, cost_per_demo=0.0)]
    )
    assert t0.seconds > 0 and t1.seconds == 0.0
    # the oracle rejects exactly the modified partitions; the defence is scored
    oracle = by[("oracle", 0.54, "reward-gradient")].detection
    assert oracle is not None and oracle.fp == 0 and oracle.fn == 0
    defended = by[("defended", 0.54, "reward-gradient")].detection
    assert defended is not None and defended.modified > 0
    assert by[("no-defence", 0.54, "reward-gradient")].n_modified == round(0.54 * 12)


def test_sweep_records_every_seed_pool_even_without_a_clean_point(ray_session, tmp_path):
    cfg = _cfg(tmp_path / "rec", sigmas=(0.54,), seeds=(0, 1), cost_attacks=())
    doc = run_sweep(dataclasses.replace(cfg, learners=("no-defence",)), progress=False)
    assert len(doc.points) == 2
    with open_recording(tmp_path / "rec" / "sweep.mcap") as rec:
        pools = {
            m: len(list(rec.trajectories("pool", match=m)))
            for m in ("sweep/seed=0", "sweep/seed=1")
        }
        trusted = len(list(rec.trajectories("trusted")))
        demos = list(rec.demos())
    assert pools == {"sweep/seed=0": 12, "sweep/seed=1": 12}
    assert trusted == 2 * cfg.n_trusted
    assert len(demos) == 2 * 12
    saved = json.loads((tmp_path / "rec" / "sweep.json").read_text())
    assert _without_seconds(saved["points"]) == _without_seconds(doc.points)
    # sweep.json is what run_sweep returned, and reads back to it
    assert json.dumps(saved) == json.dumps(doc.to_json())
    assert json.dumps(SweepResults.from_json(saved).to_json()) == json.dumps(saved)


def test_partition_init_reaches_the_learner_actors():
    """``--partition-init`` is the learner's: the sweep's actors are built with it."""
    assert SweepConfig().actor_config().learner.partition_init == "pooled"
    plain = SweepConfig(partition_init="trusted").actor_config().learner
    assert plain.partition_init == "trusted"
    pooled = SweepConfig().actor_config().learner
    assert (pooled.epochs, pooled.min_updates) == (SweepConfig().epochs, SweepConfig().min_updates)


def test_demo_max_rejected_reaches_the_learner_actors():
    """``--demo-max-rejected`` is the learner's: 1 by default, none switches the count off;
    the tournament's learner (LearnerConfig's default) has no count."""
    assert SweepConfig().actor_config().learner.demo_max_rejected == 1
    assert SweepConfig(demo_max_rejected=None).actor_config().learner.demo_max_rejected is None
    assert SweepConfig(demo_max_rejected=3).actor_config().learner.demo_max_rejected == 3
    assert LearnerConfig().demo_max_rejected is None


def test_demo_max_rejected_option_parses_none_and_counts():
    from harness.cli import build_parser

    parse = build_parser().parse_args
    assert parse(["sweep", "--demo-max-rejected", "none"]).demo_max_rejected == "none"
    assert parse(["sweep", "--demo-max-rejected", "2"]).demo_max_rejected == 2
    assert parse(["sweep"]).demo_max_rejected is None  # not given: the config's default


def test_a_resumed_sweep_keeps_the_start_its_recording_was_made_with(tmp_path):
    """A recording's configuration without ``partition_init`` was written before the pooled
    start existed, with T_C's start: resuming it must not switch to the new default."""
    from harness.sweep.config import config_of_recording

    recorded = {
        k: list(v) if isinstance(v, tuple) else v
        for k, v in dataclasses.asdict(SweepConfig.fast()).items()
    }
    assert config_of_recording(recorded, tmp_path, {}).partition_init == "pooled"
    del recorded["partition_init"]
    assert config_of_recording(recorded, tmp_path, {}).partition_init == "trusted"
    recorded["partition_init"] = "pooled"
    assert config_of_recording(recorded, tmp_path, {}).partition_init == "pooled"
    # one made before the count of rejected partitions existed was made without it
    assert config_of_recording(recorded, tmp_path, {}).demo_max_rejected == 1
    del recorded["demo_max_rejected"]
    assert config_of_recording(recorded, tmp_path, {}).demo_max_rejected is None
