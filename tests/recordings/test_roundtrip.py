"""Every record type through a real file, rebuilt bit for bit."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from components.types import EvalStats, PartitionDecision, RoundOutcome, Verdict
from recordings import RecordingError, RecordingWriter, open_recording
from recordings.records import EvalEpisode, MatchEvent
from recordings.schema import SCHEMA_VERSION, TOPICS
from tests.recordings.factories import make_mod, make_traj


def test_sample_run_round_trips_every_topic(sample_run):
    run = sample_run()
    with open_recording(run.path) as rec:
        entries = list(rec.entries())
        assert len(entries) == len(run.written)
        for entry, (topic, record, ctx) in zip(entries, run.written, strict=True):
            assert entry.topic == topic
            assert type(entry.record) is type(record)
            assert entry.record == record, topic
            for key, value in ctx.items():
                assert getattr(entry, key) == value, (topic, key)
        assert [e.sequence for e in entries] == list(range(1, len(entries) + 1))
        times = [e.log_time for e in entries]
        assert times == sorted(times) and times[0] > 1_600_000_000 * 10**9
        assert {e.topic for e in entries} == set(TOPICS)


def test_typed_accessors_and_filters(sample_run):
    run = sample_run()
    with open_recording(run.path) as rec:
        assert list(rec.trajectories()) == run.on("/pool/clean")
        assert [t.id for t in rec.trajectories("trusted")] == [0]
        assert list(rec.demos()) == run.on("/demos")
        demos_m1_r1 = [
            r for t, r, c in run.written if t == "/demos" and c["match"] == "m1" and c["round"] == 1
        ]
        assert list(rec.demos(match="m1", round=1)) == demos_m1_r1
        assert list(rec.modifications()) == run.on("/modifications")
        assert all(d.match == "m0" and d.round == 1 for d in rec.decisions(match="m0", round=1))
        assert len(list(rec.decisions(match="m0", round=1))) == 12
        assert list(rec.rounds()) == run.on("/rounds")
        assert list(rec.eval_episodes(learner="robust")) == run.on("/eval/episodes")
        assert list(rec.eval_episodes(learner="nobody")) == []
        assert list(rec.eval_stats()) == run.on("/eval/stats")
        assert list(rec.match_events(match="m1")) == [
            r for r in run.on("/matches") if r.match == "m1"
        ]


def test_acts_come_back_int64_and_arrays_read_only(sample_run):
    run = sample_run()
    with open_recording(run.path) as rec:
        traj = next(rec.demos())
        assert traj.acts.dtype == np.int64 and traj.obs.dtype == np.float32
        assert traj.obs.shape == (len(traj) + 1, 8)
        assert not traj.obs.flags.writeable


def test_special_float_bits_survive(tmp_path):
    rng = np.random.default_rng(3)
    traj = make_traj(rng, 5, steps=3)
    obs = traj.obs.copy()
    nan_payload = np.frombuffer(struct.pack("<I", 0x7FC0_1234), dtype=np.float32)[0]
    obs[0, :4] = [np.inf, -np.inf, -0.0, nan_payload]
    rews = np.array([np.nan, -0.0, 1e-45], dtype=np.float32)
    traj = traj.replace(obs=obs, rews=rews)
    stats = EvalStats(
        returns=[np.nan, -0.0, 1.5],
        seeds=[2**62, -1, 0],
        lengths=[1, 2, 3],
        mean=np.nan,
        std=0.0,
        median=-0.0,
        max=np.inf,
        min=-np.inf,
        ci95=(-1.0, 2.0),  # NaN in the ci95 tuple never compares equal (tuple ==)
    )
    path = tmp_path / "f.mcap"
    with RecordingWriter(path) as w:
        w.write_demo(traj, match="", round=0)
        w.write_eval_stats(stats)
    with open_recording(path) as rec:
        got = next(rec.demos())
        assert got == traj
        assert got.obs.tobytes() == traj.obs.tobytes()
        assert next(rec.eval_stats()) == stats


def test_edge_records(tmp_path):
    rng = np.random.default_rng(4)
    one_step = make_traj(rng, 2**40, steps=1, source="sb3:dqn ünïcode", terminated=False)
    empty_mod = make_mod(rng, one_step, k=0)
    dec = PartitionDecision(
        round=0, traj_id=1, partition=0, start=0, stop=1, occupancy=0.0, frechet=0.0,
        o_thr=0.0, f_thr=0.0, verdict=Verdict.ACCEPT_MID, beta=0.5,
    )  # fmt: skip
    out = RoundOutcome(
        match="", round=0, sigma=0.0, o_thr=0.1, f_thr=0.2, n_demos=0, n_modified=0,
        n_modified_accepted=0, winner="learner", mean_reward=-1e300,
    )  # fmt: skip
    ep = EvalEpisode(match="", round=0, learner="", seed=0, ret=0.0, length=0, x=[], y=[])
    path = tmp_path / "edge.mcap"
    with RecordingWriter(path) as w:
        w.write_trajectory(one_step, role="trusted", match="m", round=3)
        w.write_modification(empty_mod)
        w.write_decision(dec)
        w.write_round(out)
        w.write_eval_episode(ep)
        w.write_match_event(
            MatchEvent(
                match="m",
                event="end",
                expert="",
                learner="",
                seed=-5,
                status="failed",
                detail="x\ny",
            )
        )
    with open_recording(path) as rec:
        entries = list(rec.entries())
        assert [e.record for e in entries[:5]] == [one_step, empty_mod, dec, out, ep]
        assert entries[0].role == "trusted" and entries[0].match == "m" and entries[0].round == 3
        assert entries[5].record == MatchEvent("m", "end", "", "", -5, "failed", "x\ny")
        assert entries[5].round is None


def test_metadata_and_run_config(tmp_path):
    path = tmp_path / "meta.mcap"
    with RecordingWriter(path, config={"lr": 1e-3, "algo": "dqn", "nested": {"a": [1, 2]}}) as w:
        w.write_metadata("custom", {"text": "hello", "number": 3, "list": [1, 2]})
    with open_recording(path) as rec:
        meta = rec.metadata()
        assert meta["lfd_arena.format"]["format_version"] == str(SCHEMA_VERSION)
        assert meta["custom"] == {"text": "hello", "number": "3", "list": "[1, 2]"}
        assert rec.run_config() == {"lr": 1e-3, "algo": "dqn", "nested": {"a": [1, 2]}}
        versions = rec.versions()
        assert versions is not None and "mcap" in versions and "python" in versions
        assert json.loads(meta["lfd_arena.run"]["argv"])
        assert rec.summary().total_messages == 0


def test_summary(sample_run):
    run = sample_run()
    with open_recording(run.path) as rec:
        s = rec.summary()
    assert s.messages["/demos"] == len(run.on("/demos")) == 16
    assert s.total_messages == len(run.written)
    assert [m.match for m in s.matches] == ["m0", "m1"]
    m0 = s.matches[0]
    assert (m0.expert, m0.learner, m0.seed, m0.status, m0.rounds) == (
        "greedy",
        "robust",
        7,
        "ok",
        2,
    )
    assert (m0.expert_wins, m0.learner_wins) == (1, 1)
    assert s.rounds == 4 and s.start_ns <= s.end_ns
    assert s.metadata_names == ("lfd_arena.format", "lfd_arena.run")


def test_writer_rejects_bad_input(tmp_path):
    rng = np.random.default_rng(0)
    with RecordingWriter(tmp_path / "w.mcap") as w:
        with pytest.raises(RecordingError, match="role"):
            w.write_trajectory(make_traj(rng, 1), role="demo")
        with pytest.raises(RecordingError, match=r"int64|range"):
            w.write_demo(make_traj(rng, 2**64))
        with pytest.raises(ValueError, match="event"):
            MatchEvent(match="m", event="middle", expert="", learner="", seed=0)
        with pytest.raises(RecordingError, match="expected a MatchEvent"):
            w.write_match_event({"match": "m", "event": "end"})
        with pytest.raises(RecordingError, match="reserved"):
            w.write_metadata("lfd_arena.format", {})
    with pytest.raises(RecordingError, match="finished"):
        w.write_demo(make_traj(rng, 1))
    w.finish()  # idempotent
    with open_recording(tmp_path / "w.mcap") as rec:
        assert rec.summary().total_messages == 0


def test_the_learners_own_check_round_trips_and_is_nan_where_never_written(tmp_path):
    """A round's trusted_agreement / trusted_base come back as written; a recording made
    before they existed (proto3 reads the absent doubles as 0) reads them as nan."""
    import math

    common = dict(
        match="m", round=0, sigma=0.5, o_thr=0.1, f_thr=0.2, n_demos=4, n_modified=2,
        n_modified_accepted=1, winner="expert", mean_reward=10.0,
    )  # fmt: skip
    path = tmp_path / "check.mcap"
    with RecordingWriter(path) as w:
        w.write_round(RoundOutcome(**common, trusted_agreement=0.875, trusted_base=0.99))
        w.write_round(RoundOutcome(**{**common, "round": 1}))  # not measured: nan
        w.write_round(
            RoundOutcome(**{**common, "round": 2}, trusted_agreement=0.0, trusted_base=0.0)
        )
    with open_recording(path) as rec:
        a, b, old = list(rec.rounds())
    assert (a.trusted_agreement, a.trusted_base) == (0.875, 0.99)
    assert all(math.isnan(x) for r in (b, old) for x in (r.trusted_agreement, r.trusted_base))
