"""What a replay draws, per (match, round), and its log lines (recordings.replay_rounds)."""

from __future__ import annotations

import math

import numpy as np

from components.types import Modification, PartitionDecision, RoundOutcome
from recordings.reader import open_recording
from recordings.replay_collect import collect_rounds
from recordings.replay_rounds import (
    decision_line,
    entity_part,
    fmt,
    match_parts,
    modified_steps,
    outcome_line,
)


def test_entity_parts_are_readable_and_distinct():
    assert entity_part("sweep/seed=0/attack=reward-gradient/sigma=0.3") == (
        "sweep_seed_0_attack_reward-gradient_sigma_0.3"
    )
    assert entity_part("") == "_" and entity_part("..") == "_"
    parts = match_parts(["a/b", "a_b", "c", "c"])
    assert parts["c"] == "c"
    # two ids that sanitise alike keep apart by a short hash of the id
    assert parts["a/b"].startswith("a_b~") and parts["a_b"].startswith("a_b~")
    assert parts["a/b"] != parts["a_b"] and len(parts["a/b"]) == len("a_b~") + 6


def test_fmt_and_the_log_lines():
    assert (fmt(math.nan), fmt(math.inf), fmt(-math.inf), fmt(0.123456)) == (
        "nan",
        "inf",
        "-inf",
        "0.123",
    )
    dec = PartitionDecision(
        round=2,
        traj_id=7,
        partition=1,
        start=10,
        stop=20,
        occupancy=0.25,
        frechet=3.5,
        o_thr=0.5,
        f_thr=math.inf,
        verdict="accept_mid",
        beta=0.25,
    )
    assert decision_line(dec, modified=True) == (
        "match - round 2 demo 7 partition 1: o=0.25 (thr 0.5) f=3.5 (thr inf) -> accept_mid "
        "[modified] steps 10-19, beta=0.25"
    )
    out = RoundOutcome("m", 3, 0.54, 0.5, 2.0, 10, 5, 2, "learner", -120.0)
    assert outcome_line(out) == (
        "match m round 3: learner wins; sigma_adv=0.54, o_Thr=0.5, f_Thr=2, 5/10 demos modified, "
        "2 of them accepted, mean reward -120"
    )


def test_modified_steps():
    mod = Modification(
        traj_id=1,
        attack="x",
        steps=[8, 2, 5],
        src_steps=[-1] * 3,
        old_acts=[0] * 3,
        new_acts=[1] * 3,
        sigma=0.5,
        n_flips=3,
        cost=1.0,
    )
    assert modified_steps(mod, 2, 8).tolist() == [2, 5]
    got = modified_steps(None, 0, 100)
    assert got.dtype == np.int64 and got.tolist() == []


def test_collect_rounds_groups_a_recording_by_match_and_round(sample_run):
    run = sample_run(matches=("m0", "m1"), rounds=2, demos=4)
    with open_recording(run.path) as rec:
        rounds = collect_rounds(rec, match=None, round=None, trajectory=None)
        assert list(rounds) == [("m0", 0), ("m0", 1), ("m1", 0), ("m1", 1)]
        for (m, r), rnd in rounds.items():
            assert (rnd.match, rnd.round) == (m, r)
            assert [d.id for d in rnd.demos] == [1, 2, 3, 4]
            assert sorted(rnd.mods) == [2, 4]  # the factory modifies the even demonstrations
            assert rnd.outcome is not None and rnd.outcome.round == r
            for traj_id, decs in rnd.decisions.items():
                assert [d.partition for d in decs] == [0, 1, 2]
                assert all(d.traj_id == traj_id for d in decs)
            assert rnd.n_records == len(rnd.demos) + len(rnd.episodes)
        one = collect_rounds(rec, match="m1", round=1, trajectory=2)
        assert list(one) == [("m1", 1)]
        assert [d.id for d in one["m1", 1].demos] == [2] and list(one["m1", 1].mods) == [2]
