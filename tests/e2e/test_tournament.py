"""A small tournament on a real local Ray instance, through the CLI."""

import json

import numpy as np

from harness.cli import main


def test_tournament_end_to_end(ray_session, tmp_path, capsys):
    cfg = tmp_path / "t.toml"
    cfg.write_text("[tournament]\nrounds = 2\nexpert_strategies = ['fixed', 'paper']\n")
    code = main(
        [
            "tournament",
            "--fast",
            "--config",
            str(cfg),
            "--out",
            str(tmp_path),
            "--run-id",
            "run1",
            "-q",
            "--learner-strategies",
            "accept-all,paper",
            "--dagger",
            "2",
        ]
    )
    _, err = capsys.readouterr()
    assert code == 0, err
    run = tmp_path / "run1"
    res = json.loads((run / "results.json").read_text())
    assert (run / "report.md").exists() and (run / "payoff.png").exists()
    c = res["config"]
    n_played = len(c["expert_strategies"]) * len(c["learner_strategies"]) * len(c["seeds"])
    n_matches = n_played + len(c["seeds"])  # one reference match per seed
    assert n_played == 4 and len(res["matches"]) == n_matches
    assert sum(m["reference"] for m in res["matches"]) == len(c["seeds"])
    assert all(len(m["rounds"]) == c["rounds"] for m in res["matches"])
    assert abs(sum(res["nash"]["learner"].values()) - 1) < 1e-6
    # the final evaluation of every match, the references and each strategy's worst case
    assert all(len(m["final_returns"]) == c["n_final_eval"] for m in res["matches"])
    ref = next(m for m in res["matches"] if m["reference"])
    assert len(ref["trusted_only_final_returns"]) == c["n_final_eval"]
    assert res["references"]["trusted_only"]["mean"] == ref["trusted_only_final_reward"]
    for row in res["leaderboard"]:
        worst = min(row["against"][e]["mean"] for e in c["expert_strategies"])
        assert row["worst_final_reward"] == worst
    assert set(res["curves"]) == {"accept-all", "paper", "clean (reference)"}
    assert (run / "rounds.png").exists()

    from recordings.reader import open_recording

    rec = open_recording(run / "tournament.mcap")
    n_rounds = n_matches * c["rounds"]
    demos = list(rec.demos())
    dagger = [t for t in demos if t.source == "dagger"]
    n_dagger = (
        sum(h["n_demos"] for m in res["matches"] for h in m["rounds"]) - n_rounds * c["n_demos"]
    )
    assert len(demos) == n_rounds * c["n_demos"] + n_dagger and len(dagger) == n_dagger > 0
    assert len(list(rec.rounds())) == n_rounds
    # every demonstration, DAgger-labelled rollouts included, passed the filter
    assert len(list(rec.decisions())) == len(demos) * c["n_partitions"]
    assert {d.traj_id for d in rec.decisions() if d.traj_id >= 2_000_000} == {t.id for t in dagger}
    n_mod = sum(h["n_modified"] for m in res["matches"] for h in m["rounds"])
    assert len(list(rec.modifications())) == n_mod > 0
    n_final = (n_matches + len(c["seeds"])) * c["n_final_eval"]  # + trusted-only per seed
    assert len(list(rec.eval_episodes())) == n_rounds * c["n_eval"] + n_final
    # the same config and seed give the same results
    code = main(
        [
            "tournament",
            "--fast",
            "--config",
            str(cfg),
            "--out",
            str(tmp_path),
            "--run-id",
            "run2",
            "-q",
            "--learner-strategies",
            "accept-all,paper",
            "--max-active",
            "1",
            "--dagger",
            "2",
        ]
    )
    assert code == 0
    res2 = json.loads((tmp_path / "run2" / "results.json").read_text())
    for a, b in zip(res["matches"], res2["matches"], strict=True):
        assert a["match"] == b["match"]
        assert np.allclose(
            [h["mean_reward"] for h in a["rounds"]], [h["mean_reward"] for h in b["rounds"]]
        )
        assert [h["winner"] for h in a["rounds"]] == [h["winner"] for h in b["rounds"]]
        assert a["final_returns"] == b["final_returns"]
    decs1 = sorted(
        (d.match, d.round, d.traj_id, d.partition, d.verdict.value) for d in rec.decisions()
    )
    rec2 = open_recording(tmp_path / "run2" / "tournament.mcap")
    decs2 = sorted(
        (d.match, d.round, d.traj_id, d.partition, d.verdict.value) for d in rec2.decisions()
    )
    assert decs1 == decs2
