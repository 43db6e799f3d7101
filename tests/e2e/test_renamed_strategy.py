"""A recording made before the learner strategy ``no-defence`` was renamed ``accept-all``
resumes with ``lfd-arena tournament --resume`` (same results as an uninterrupted run, the
recording's names kept), and audits and replays.

Such a recording is made here from a new one by renaming, message by message, what the
code before the rename named differently: the learner strategy in the run configuration,
the match ids of its matches and the learner's name in match events and evaluation episodes
(every number was the same then: the match's random stream is keyed on the old name)."""

from __future__ import annotations

import json
import shutil

from harness.cli import main
from harness.tournament.config import TournamentConfig
from harness.tournament.game import match_id
from recordings.reader import open_recording
from recordings.schema import TOPIC_TYPES, message_class
from recordings.writer import RecordingWriter
from tests.reliability.faults import comparable, recorded

OLD, NEW = "no-defence", "accept-all"


def _as_before_the_rename(src, dst, ids: dict[str, str], rounds: int) -> None:
    """``src`` as the code before the rename recorded it, cut after its first ``rounds``
    round outcomes (a run interrupted there)."""
    with open_recording(src) as rec:
        config = rec.run_config()
        assert config is not None
        config["learner_strategies"] = [
            OLD if n == NEW else n for n in config["learner_strategies"]
        ]
        with RecordingWriter(dst, config=config) as w:
            done = 0
            for entry, data in rec.encoded_entries():
                msg = message_class(TOPIC_TYPES[entry.topic]).FromString(data)
                msg.match = ids.get(msg.match, msg.match)
                if entry.topic in ("/pool/clean", "/demos") and msg.ref:  # what it refers to
                    msg.ref_match = ids.get(msg.ref_match, msg.ref_match)
                if "learner" in msg.DESCRIPTOR.fields_by_name and msg.learner == NEW:
                    msg.learner = OLD
                w.write_encoded(entry.topic, msg.SerializeToString())
                done += entry.topic == "/rounds"
                if done == rounds:
                    break


def _renamed(x):
    """``x`` (nested tuples and lists) with the new name replaced by the old one."""
    if isinstance(x, str):
        return x.replace(NEW, OLD)
    if isinstance(x, tuple | list):
        return type(x)(_renamed(v) for v in x)
    return x


def _same(a, b) -> bool:
    """Equal, NaN included (as JSON text: floats to the last bit, keys sorted)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def _names(mcap) -> tuple[set[str], set[str]]:
    """Match ids and learner names of every message of a recording."""
    with open_recording(mcap) as rec:
        entries = [e for e, _ in rec.encoded_entries()]
    learners = {e.learner for e in entries if e.learner} | {
        e.record.learner for e in entries if e.topic == "/matches"
    }
    return {e.match for e in entries}, learners


def test_a_recording_made_before_the_rename_resumes_audits_and_replays(
    ray_session, tmp_path, capsys
):
    from harness.tournament.run import run_tournament

    # the random expert draws from the match's stream: the resume draws again and must find the
    # recorded sigmas (whatever the recording calls a match, its stream is keyed on one name;
    # that this name gives the draws of before the rename: tests/harness/test_renamed_strategy.py)
    # one match at a time: the cut after 7 rounds holds rounds of both matches of accept-all
    cfg = TournamentConfig.fast(
        expert_strategies=("random", "paper"),
        learner_strategies=(NEW, "paper"),
        rounds=3,
        max_active=1,
    )
    run_tournament(cfg, progress=False, out_dir=tmp_path / "full")
    full = json.loads((tmp_path / "full" / "results.json").read_text())
    ids = {
        m["match"]: match_id(m["expert"], OLD, m["seed"])
        for m in full["matches"]
        if m["learner"] == NEW and not m["reference"]
    }
    assert len(ids) == 2 and all(NEW in m and OLD in o for m, o in ids.items())
    total = len(full["matches"]) * cfg.rounds
    run = tmp_path / "old"
    run.mkdir()
    _as_before_the_rename(tmp_path / "full" / "tournament.mcap", run / "tournament.mcap", ids, 7)
    old = tmp_path / "old.mcap"
    shutil.copy(run / "tournament.mcap", old)
    matches, learners = _names(old)
    assert set(ids.values()) <= matches and not any(NEW in m for m in matches)
    assert OLD in learners and NEW not in learners
    capsys.readouterr()

    # the recording as it was made audits and replays
    assert main(["audit", str(old)]) == 0
    out = capsys.readouterr().out
    assert all(m in out for m in ids.values()) and "rounds: 7" in out
    assert main(["audit", str(old), "--detection"]) == 0
    assert main(["audit", str(old), "--export", str(tmp_path / "d.csv")]) == 0
    with open_recording(old) as rec:
        traj = next(e.record.id for e in rec.entries("/demos") if e.match in ids.values())
    assert main(["audit", str(old), "--trajectory", str(traj)]) == 0
    assert main(["replay", str(old), "--out", str(tmp_path / "old.rrd"), "-q"]) == 0
    assert (tmp_path / "old.rrd").stat().st_size > 0
    capsys.readouterr()

    # it resumes: the configuration maps the old name (one line on stderr), the matches keep
    # their recorded names, and every number is the uninterrupted run's
    assert main(["tournament", "--resume", str(run), "-q"]) == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if OLD in line]
    assert len(notes) == 1 and f"{OLD!r} is now called {NEW!r}" in notes[0], err
    assert "Traceback" not in err
    res = json.loads((run / "results.json").read_text())
    assert res["resumed_rounds"] == 7 < total
    assert res["config"] == full["config"] and res["learner_strategies"] == [NEW, "paper"]
    assert [m["match"] for m in res["matches"]] == [
        ids.get(m["match"], m["match"]) for m in full["matches"]
    ]
    back = {o: n for n, o in ids.items()}
    for m in res["matches"]:
        m["match"] = back.get(m["match"], m["match"])
    assert _same(comparable(res), comparable(full))
    for key in (
        "leaderboard",
        "payoff_matrix",
        "round_payoff_matrix",
        "nash",
        "curves",
        "references",
    ):
        assert _same(res[key], full[key]), key

    # the resumed recording names the learner one way, the old one, in every match
    matches, learners = _names(run / "tournament.mcap")
    assert set(ids.values()) <= matches and not any(NEW in m for m in matches)
    assert OLD in learners and NEW not in learners
    want = {
        k: sorted(_renamed(v)) for k, v in recorded(tmp_path / "full" / "tournament.mcap").items()
    }
    got = recorded(run / "tournament.mcap")
    for key in want:
        assert repr(got[key]) == repr(want[key]), key
    assert main(["audit", str(run / "tournament.mcap")]) == 0
    assert f"rounds: {total}" in capsys.readouterr().out
