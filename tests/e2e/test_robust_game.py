"""The game's learner is the robust defence, and the report says how the game moved (a real
local Ray instance, real LunarLander episodes, the real recording read back): the learner
actor's recorded decisions are Algorithm 1's with the transition check, recomputed here
from the recorded demonstrations; fixed experts play the attack they name and fixed
learners the scale they name; results.json and the report carry the moves, the moves x
attacks rounds against the best response and each learner strategy's exploitability."""

from __future__ import annotations

import dataclasses
import json

from components.experts import load_expert
from components.learner import DefendedLearner
from components.transitions import TransitionCheck
from harness.cli import main
from harness.distributed.actors import trusted_set
from harness.tournament.config import TournamentConfig
from recordings.reader import open_recording


def test_the_robust_learner_in_a_real_tournament(ray_session, tmp_path, capsys):
    from harness.tournament.run import run_tournament

    cfg = TournamentConfig.fast(
        expert_strategies=("fixed:0.81:state-noise", "best"),
        learner_strategies=("fixed:2", "self-check"),
        rounds=2,
        probe_episodes=2,
        references=False,
    )
    assert cfg.transitions
    run_tournament(cfg, progress=False, out_dir=tmp_path)
    res = json.loads((tmp_path / "results.json").read_text())
    by = {(m["expert"], m["learner"]): m for m in res["matches"]}
    noise = by[("fixed:0.81:state-noise", "fixed:2")]
    assert all(r["attack"] == "state-noise" and r["sigma"] == 0.81 for r in noise["rounds"])
    assert all(r["o_scale"] == r["f_scale"] == 2.0 for r in noise["rounds"])
    assert res["moves"]["fixed:2"]["*"]["share"] == 0.0
    assert res["moves"]["fixed:2"]["*"]["moves"] == [[2.0, 2.0]]
    assert {r["learner"] for r in res["exploitability"]} == {"fixed:2", "self-check"}
    played = {(r["attack"], r["sigma"]) for r in res["moves_by_attack"]["self-check"]}
    best = by[("best", "self-check")]["rounds"]
    assert played == {(r["attack"], r["sigma"]) for r in best}
    # the learner's own check: a share of T_C's steps, T_C's policy's the same all match long
    checks = [r for m in res["matches"] for r in m["rounds"]]
    assert all(0.0 <= r["trusted_agreement"] <= 1.0 for r in checks)
    assert len({(m["seed"], r["trusted_base"]) for m in res["matches"] for r in m["rounds"]}) == 1
    # the recording's size estimated before the run: within a factor of 2 of the file
    from harness.limits import estimate_recording

    size = (tmp_path / "tournament.mcap").stat().st_size
    assert 0.5 <= size / estimate_recording(cfg).bytes <= 2.0
    report = (tmp_path / "report.md").read_text()
    assert "Exploitability of each learner strategy" in report
    assert "How often each learner strategy changed its move" in report

    # round 0 of the state-noise match, decided again here from the recording's demonstrations
    acfg = cfg.actor_config()
    trusted = trusted_set(load_expert(cfg.expert), 0, cfg.n_trusted)
    with open_recording(tmp_path / "tournament.mcap") as rec:
        demos = list(rec.demos(match=noise["match"], round=0))
        recorded = list(rec.decisions(match=noise["match"], round=0))
    learner = DefendedLearner(trusted, acfg.learner, seed=0)
    r0 = noise["rounds"][0]
    _, mine, _ = learner.play(demos, r0["o_thr"], r0["f_thr"], r0["demo_thr"], match=noise["match"])
    assert mine == recorded
    # and the check did something there: demonstrations Algorithm 1's rule would keep
    without = DefendedLearner(trusted, dataclasses.replace(acfg.learner, transitions=False), seed=0)
    _, plain, _ = without.play(
        demos, r0["o_thr"], r0["f_thr"], r0["demo_thr"], match=noise["match"]
    )
    assert TransitionCheck.fit(trusted).apply(demos, plain) == recorded
    assert sum(d.accepted for d in plain) > sum(d.accepted for d in recorded)

    # the audit explains such a rejection: Algorithm 1's rule kept a partition, the check not
    caught = next(
        p.traj_id for p, r in zip(plain, recorded, strict=True) if p.accepted > r.accepted
    )
    capsys.readouterr()
    argv = ["audit", str(tmp_path / "tournament.mcap"), "--trajectory", str(caught)]
    assert main([*argv, "--match", noise["match"], "--round", "0"]) == 0
    story = capsys.readouterr().out
    assert "transition check:" in story and "(rejected whole)" in story


def test_a_resumed_self_check_match_replays_its_own_check(ray_session, tmp_path, capsys):
    """The self-check strategy moves on the learner's check, which the recording holds: a
    run cut after its first rounds and resumed ends with the uninterrupted run's numbers."""
    from harness.tournament.run import run_tournament
    from tests.e2e.test_best_response_probe import _cut, _resume
    from tests.reliability.faults import comparable

    cfg = TournamentConfig.fast(
        expert_strategies=("fixed:0.81:reward-gradient",),
        learner_strategies=("self-check",),
        rounds=3,
        references=False,
    )
    run_tournament(cfg, progress=False, out_dir=tmp_path / "full")
    full = json.loads((tmp_path / "full" / "results.json").read_text())
    run = tmp_path / "cut"
    run.mkdir()
    _cut(tmp_path / "full" / "tournament.mcap", run / "tournament.mcap", 2)
    res, _ = _resume(run, capsys)
    assert res["resumed_rounds"] == 2
    assert comparable(res) == comparable(full)
