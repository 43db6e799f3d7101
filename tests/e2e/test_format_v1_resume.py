"""A real tournament's recording (a real local Ray instance, real LunarLander episodes) in
today's format holds references and is smaller than the same records written whole; the
same run as format version 1 wrote it, cut after some rounds, audits, replays and resumes
with ``lfd-arena tournament --resume`` to the uninterrupted run's numbers, and the resumed
recording holds the uninterrupted run's records."""

from __future__ import annotations

import json

from mcap.reader import make_reader

from harness.cli import main
from harness.tournament.config import TournamentConfig
from recordings.convert import rewrite
from recordings.reader import open_recording
from recordings.schema import message_class
from tests.recordings.v1 import write_version_1
from tests.reliability.faults import comparable, recorded


def _refs(path) -> dict[str, int]:
    """References per trajectory topic, read from the raw messages."""
    cls = message_class("Trajectory")
    out = {"/pool/clean": 0, "/demos": 0}
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages(topics=list(out)):
            out[channel.topic] += bool(cls.FromString(m.data).ref)
    return out


def _demos(path) -> list[tuple[str, int, int, bytes, bytes, bytes]]:
    with open_recording(path) as rec:
        return sorted(
            (e.match, int(e.round or 0), e.record.id, e.record.obs.tobytes(),
             e.record.acts.tobytes(), e.record.rews.tobytes())
            for e in rec.entries("/demos")
        )  # fmt: skip


def test_a_version_1_recording_of_a_real_run_resumes_to_the_same_results(
    ray_session, tmp_path, capsys
):
    from harness.tournament.run import run_tournament

    cfg = TournamentConfig.fast(
        expert_strategies=("fixed", "paper"),
        learner_strategies=("accept-all", "paper"),
        rounds=3,
        max_active=1,
    )
    run_tournament(cfg, progress=False, out_dir=tmp_path / "full")
    mcap = tmp_path / "full" / "tournament.mcap"
    full = json.loads((tmp_path / "full" / "results.json").read_text())
    refs = _refs(mcap)
    # every seed's pool after its first match's, and the demonstrations drawn from it
    assert refs["/pool/clean"] > 0 and refs["/demos"] > 0
    whole = rewrite(mcap, tmp_path / "whole.mcap", compact=False)
    assert whole.bytes_out > whole.bytes_in  # the same records, written whole, take more
    total = len(full["matches"]) * cfg.rounds

    run = tmp_path / "old"
    run.mkdir()
    rounds = [0]

    def seventh_round(entry) -> bool:
        rounds[0] += entry.topic == "/rounds"
        return rounds[0] == 7

    write_version_1(mcap, run / "tournament.mcap", until=seventh_round)
    old = run / "tournament.mcap"
    with open_recording(old) as rec:
        assert rec.format_version == "1" and sum(1 for _ in rec.rounds()) == 7
        traj = next(e.record.id for e in rec.entries("/demos"))
    assert _refs(old) == {"/pool/clean": 0, "/demos": 0}
    capsys.readouterr()
    assert main(["audit", str(old)]) == 0
    assert "rounds: 7" in capsys.readouterr().out
    assert main(["audit", str(old), "--trajectory", str(traj)]) == 0
    assert main(["replay", str(old), "--out", str(tmp_path / "old.rrd"), "-q"]) == 0
    capsys.readouterr()

    assert main(["tournament", "--resume", str(run), "-q"]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    res = json.loads((run / "results.json").read_text())
    assert res["resumed_rounds"] == 7 < total
    assert json.dumps(comparable(res), sort_keys=True) == json.dumps(
        comparable(full), sort_keys=True
    )
    resumed = run / "tournament.mcap"
    with open_recording(resumed) as rec:
        assert rec.format_version == "2"
    assert _refs(resumed)["/demos"] > 0  # the rounds played after the resume refer to pools
    got, want = recorded(resumed), recorded(mcap)
    for key in want:
        assert repr(got[key]) == repr(want[key]), key
    assert _demos(resumed) == _demos(mcap)
