"""``lfd-arena audit``: summary, one demonstration's story, detection, export."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from components.types import MatchEvent, Modification, PartitionDecision, RoundOutcome, Verdict
from harness.cli import main
from recordings import RecordingWriter, open_recording
from recordings.audit import EXPORT_COLUMNS, decision_rows, detection
from tests.recordings.factories import make_traj


def _dec(match, rnd, tid, part, start, stop, verdict, o=0.1, f=0.9):
    beta = {"accept_hi": 1.0, "accept_mid": 0.5, "reject": 0.0}[verdict]
    return PartitionDecision(
        round=rnd, traj_id=tid, partition=part, start=start, stop=stop, occupancy=o,
        frechet=f, o_thr=0.5, f_thr=0.5, verdict=Verdict(verdict), beta=beta, match=match,
    )  # fmt: skip


@pytest.fixture
def known_run(tmp_path):
    """Two matches; in match 'm' round 0 demo 1 is modified at steps 5 and 20."""
    rng = np.random.default_rng(0)
    t1, t2 = make_traj(rng, 1, steps=30), make_traj(rng, 2, steps=30)
    mod = Modification(
        traj_id=1, attack="reward-gradient", steps=[5, 20], src_steps=[3, -1],
        old_acts=[int(t1.acts[5]), int(t1.acts[20])], new_acts=[(int(t1.acts[5]) + 1) % 4, int(t1.acts[20])],
        sigma=0.25, n_flips=2, cost=1.5,
    )  # fmt: skip
    acts, obs = t1.acts.copy(), t1.obs.copy()
    acts[mod.steps] = mod.new_acts
    obs[5] = t1.obs[3]
    demo1 = t1.replace(acts=acts, obs=obs)
    path = tmp_path / "known.mcap"
    with RecordingWriter(path) as w:
        w.write_trajectory(t1)
        w.write_trajectory(t2)
        w.write_match_event(
            MatchEvent(match="m", event="start", expert="greedy", learner="robust", seed=3)
        )
        w.write_demo(demo1, match="m", round=0)
        w.write_modification(mod, match="m", round=0)
        w.write_demo(t2, match="m", round=0)
        for d in [
            _dec("m", 0, 1, 0, 0, 10, "reject", o=0.7, f=0.8),  # modified (step 5), rejected
            _dec("m", 0, 1, 1, 10, 20, "reject"),  # clean (20 is not in [10, 20)), rejected
            _dec("m", 0, 1, 2, 20, 30, "accept_mid", o=0.5),  # modified (step 20), accepted
            _dec("m", 0, 2, 0, 0, 10, "accept_hi"),
            _dec("m", 0, 2, 1, 10, 20, "accept_hi"),
            _dec("m", 0, 2, 2, 20, 30, "reject"),
            _dec("m", 1, 1, 0, 0, 30, "accept_hi"),  # round 1: demo 1 sent clean
        ]:
            w.write_decision(d)
        w.write_round(RoundOutcome("m", 0, 0.25, 0.5, 0.5, 2, 1, 1, "expert", 12.5))
        w.write_round(RoundOutcome("m", 1, 0.0, 0.5, 0.5, 1, 0, 0, "learner", 99.0))
        w.write_match_event(
            MatchEvent(
                match="m", event="end", expert="greedy", learner="robust", seed=3, status="ok"
            )
        )
        w.write_decision(_dec("k", 0, 2, 0, 0, 30, "reject"))
        w.write_round(RoundOutcome("k", 0, 0.0, 0.5, 0.5, 1, 0, 0, "learner", 1.0))
    return path


def test_detection_counts(known_run):
    with open_recording(known_run) as rec:
        rep = detection(rec)
    c = rep.per_round[("m", 0)]
    assert (c.modified_rejected, c.modified_accepted, c.clean_rejected, c.clean_accepted) == (
        1,
        1,
        2,
        2,
    )
    assert c.precision == pytest.approx(1 / 3) and c.recall == pytest.approx(1 / 2)
    r1 = rep.per_round[("m", 1)]
    assert (r1.clean_accepted, r1.precision, r1.recall) == (1, None, None)
    assert rep.per_match["m"].total == 7 and rep.per_match["k"].clean_rejected == 1
    assert rep.overall.total == 8 and rep.overall.precision == pytest.approx(1 / 4)
    text = rep.text()
    assert "0.333" in text and "n/a" in text


def test_detection_cli_filters(known_run, capsys):
    assert main(["audit", str(known_run), "--detection", "--match", "k"]) == 0
    out = capsys.readouterr().out
    assert "k " in out and "m " not in out.replace("mod ", "")


def test_summary_cli(known_run, capsys):
    assert main(["audit", str(known_run)]) == 0
    out = capsys.readouterr().out
    assert "/decisions" in out and "8" in out
    assert "matches: 2, rounds: 3" in out
    assert "greedy" in out and "robust" in out
    assert "time span:" in out


def test_trajectory_story(known_run, capsys):
    assert main(["audit", str(known_run), "--trajectory", "1", "--round", "0", "--match", "m"]) == 0
    out = capsys.readouterr().out
    assert "demonstration 1, match m, round 0" in out
    assert "attack reward-gradient" in out and "sigma 0.25" in out
    lines = out.splitlines()
    step5 = next(line for line in lines if line.strip().startswith("5 "))
    assert "step 3" in step5 and "->" in step5
    step20 = next(line for line in lines if line.strip().startswith("20 "))
    assert "unchanged" in step20 and " - " in step20
    part0 = next(line for line in lines if line.strip().startswith("0 ") and "[0, 10)" in line)
    assert "yes (1)" in part0 and "0.7 > 0.5" in part0 and "reject" in part0
    part2 = next(line for line in lines if "[20, 30)" in line)
    assert "0.5 = 0.5" in part2 and "accept_mid" in part2
    assert "round outcome: winner expert" in out
    assert "1 of 3 partitions accepted" in out
    assert "clean original (pool): 30 steps" in out and "actions: 1, states: 1" in out


def test_trajectory_story_all_rounds(known_run, capsys):
    assert main(["audit", str(known_run), "--trajectory", "1"]) == 0
    out = capsys.readouterr().out
    assert "appears in 2 (match, round) pairs" in out
    assert "round 1" in out and "modification: none" in out


def test_export_csv(known_run, tmp_path, capsys):
    out = tmp_path / "decisions.csv"
    assert main(["audit", str(known_run), "--export", str(out)]) == 0
    assert "wrote 8 decisions" in capsys.readouterr().out
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == EXPORT_COLUMNS
    assert [r["modified"] for r in rows[:3]] == ["True", "False", "True"]
    assert rows[0]["attack"] == "reward-gradient" and rows[1]["attack"] == "reward-gradient"
    with open_recording(known_run) as rec:
        expected = decision_rows(rec)
    assert [float(r["occupancy"]) for r in rows] == [r["occupancy"] for r in expected]
    # no overwrite without --overwrite; the old file stays
    out.write_text("keep me")
    assert main(["audit", str(known_run), "--export", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert out.read_text() == "keep me"
    assert main(["audit", str(known_run), "--export", str(out), "--overwrite"]) == 0
    assert out.read_text().startswith("match,round,")
    assert list(tmp_path.glob(".*.tmp")) == []


def test_export_parquet(known_run, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "decisions.parquet"
    assert main(["audit", str(known_run), "--export", str(out), "--round", "0"]) == 0
    table = pq.read_table(out)
    assert table.column_names == list(EXPORT_COLUMNS)
    assert table.num_rows == 7
    assert table.column("modified").to_pylist()[:3] == [True, False, True]


def test_a_named_decision_stream_is_kept_apart_from_the_refereed_one(known_run, tmp_path, capsys):
    """Decisions written under a learner name (a sweep's other variants) are not the refereed
    ones: the default audit ignores them, ``--learner NAME`` reads exactly them, and a name
    the recording does not hold is refused in one line with exit code 2."""
    run = tmp_path / "streams.mcap"
    with RecordingWriter(run) as w:
        w.write_demo(make_traj(np.random.default_rng(1), 7, steps=20), match="p", round=0)
        w.write_decision(_dec("p", 0, 7, 0, 0, 10, "accept_hi"))
        w.write_decision(_dec("p", 0, 7, 1, 10, 20, "accept_hi"))
        w.write_decision(_dec("p", 0, 7, 0, 0, 10, "reject"), learner="repair")
    with open_recording(run) as rec:
        assert rec.decision_learners() == ["", "repair"]
        assert [d.verdict for d in rec.decisions()] == [Verdict.ACCEPT_HI] * 2
        assert [d.verdict for d in rec.decisions(learner="repair")] == [Verdict.REJECT]
        assert len(list(rec.decisions(learner=None))) == 3
        assert detection(rec, learner="repair").overall.clean_rejected == 1
        assert detection(rec).overall.clean_accepted == 2
    assert (
        main(["audit", str(run), "--export", str(tmp_path / "r.csv"), "--learner", "repair"]) == 0
    )
    assert "wrote 1 decisions" in capsys.readouterr().out
    assert main(["audit", str(run), "--detection", "--learner", "defended"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no decisions recorded for learner 'defended'" in err[0]
    assert "repair" in err[0]
    assert main(["audit", str(run), "--learner", "repair"]) == 2  # needs a mode
    assert "--learner" in capsys.readouterr().err


@pytest.mark.parametrize("count", [1, None])
def test_the_story_names_the_count_that_rejected_a_demonstration_whole(tmp_path, count):
    """A sweep's `defended` rejects whole a demonstration of which Algorithm 1's rule rejects
    more than ``demo_max_rejected`` partitions: the story recomputes the rule on the recorded
    scores and says so, where the mean o alone would not have rejected it; a variant
    recorded under its name (which decides without the check) gets no such lines."""
    from recordings.audit import trajectory_story

    run = tmp_path / "count.mcap"
    o = [0.7, 0.1, 0.1, 0.7, 0.1]  # with f = 0.8 / 0.9 > f_thr: partitions 0 and 3 rejected
    f = [0.8, 0.9, 0.9, 0.8, 0.9]
    with RecordingWriter(run) as w:
        w.write_run_config({"learners": ["defended", "partition-rule"], "demo_max_rejected": count})
        w.write_demo(make_traj(np.random.default_rng(2), 7, steps=50), match="p", round=0)
        for i in range(5):
            w.write_decision(_dec("p", 0, 7, i, 10 * i, 10 * i + 10, "reject", o=o[i], f=f[i]))
            rule = "reject" if o[i] > 0.5 else "accept_mid"
            w.write_decision(
                _dec("p", 0, 7, i, 10 * i, 10 * i + 10, rule, o=o[i], f=f[i]),
                learner="partition-rule",
            )
        w.write_round(RoundOutcome("p", 0, 0.5, 0.5, 0.5, 1, 0, 0, "learner", 1.0, demo_thr=0.6))
    with open_recording(run) as rec:
        story = trajectory_story(rec, 7)
        named = trajectory_story(rec, 7, learner="partition-rule")
    assert "demonstration-level check: mean o 0.34 < demo_thr 0.6" in story
    assert "(rejected whole)" not in story.split("count of")[0]  # not by the mean o
    line = "count of rejected partitions: Algorithm 1's rule rejects 2 of 5, more than"
    if count is None:
        assert "count of rejected partitions" not in story
    else:
        assert f"{line} demo_max_rejected 1 (rejected whole)" in story
    assert "demonstration-level check" not in named and "count of" not in named
