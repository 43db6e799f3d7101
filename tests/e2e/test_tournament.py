"""A small tournament on a real local Ray instance, through the CLI."""

import json

import numpy as np

from harness.cli import main


def test_tournament_end_to_end(ray_session, tmp_path, capsys):
    cfg = tmp_path / "t.toml"
    cfg.write_text("[tournament]\nrounds = 2\nexpert_strategies = ['fixed', 'paper']\n")
    code = main(["tournament", "--fast", "--config", str(cfg), "--out", str(tmp_path),
                 "--run-id", "run1", "-q", "--learner-strategies", "no-defence,paper"])
    _, err = capsys.readouterr()
    assert code == 0, err
    run = tmp_path / "run1"
    res = json.loads((run / "results.json").read_text())
    assert (run / "report.md").exists() and (run / "payoff.png").exists()
    c = res["config"]
    n_matches = len(c["expert_strategies"]) * len(c["learner_strategies"]) * len(c["seeds"])
    assert len(res["matches"]) == n_matches == 4
    assert all(len(m["rounds"]) == c["rounds"] for m in res["matches"])
    assert abs(sum(res["nash"]["learner"].values()) - 1) < 1e-6

    from recordings.reader import open_recording

    rec = open_recording(run / "tournament.mcap")
    n_rounds = n_matches * c["rounds"]
    assert len(list(rec.demos())) == n_rounds * c["n_demos"]
    assert len(list(rec.rounds())) == n_rounds
    assert len(list(rec.decisions())) == n_rounds * c["n_demos"] * c["n_partitions"]
    n_mod = sum(h["n_modified"] for m in res["matches"] for h in m["rounds"])
    assert len(list(rec.modifications())) == n_mod > 0
    assert len(list(rec.eval_episodes())) == n_rounds * c["n_eval"]
    # the same config and seed give the same results
    code = main(["tournament", "--fast", "--config", str(cfg), "--out", str(tmp_path),
                 "--run-id", "run2", "-q", "--learner-strategies", "no-defence,paper",
                 "--max-active", "1"])
    assert code == 0
    res2 = json.loads((tmp_path / "run2" / "results.json").read_text())
    for a, b in zip(res["matches"], res2["matches"], strict=True):
        assert a["match"] == b["match"]
        assert np.allclose([h["mean_reward"] for h in a["rounds"]], [h["mean_reward"] for h in b["rounds"]])
        assert [h["winner"] for h in a["rounds"]] == [h["winner"] for h in b["rounds"]]
    decs1 = sorted((d.match, d.round, d.traj_id, d.partition, d.verdict.value) for d in rec.decisions())
    rec2 = open_recording(tmp_path / "run2" / "tournament.mcap")
    decs2 = sorted((d.match, d.round, d.traj_id, d.partition, d.verdict.value) for d in rec2.decisions())
    assert decs1 == decs2
