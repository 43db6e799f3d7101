"""The best-response expert's probe of its arms in real tournaments (a real local Ray
instance, real LunarLander episodes): what results.json reports is the surrogate's reward
of :func:`harness.distributed.actors.probe_arms` for the match's seed, both matches of a seed start from
the same probe, and a run resumed from its recording measures it again and continues to
the uninterrupted run's numbers; a recording made before the probe existed resumes
without one."""

from __future__ import annotations

import json
import re

from harness.cli import main
from harness.distributed.actors import attacker_set, clean_pool, fitted_attack, probe_arms
from harness.tournament.config import TournamentConfig
from recordings.reader import open_recording
from recordings.writer import RecordingWriter
from tests.reliability.faults import comparable


def _cut(src, dst, rounds: int, drop: str | None = None) -> None:
    """``src`` cut after its first ``rounds`` round outcomes (a run interrupted there);
    ``drop``: a key removed from the run configuration it records."""
    with open_recording(src) as rec:
        config = rec.run_config()
        assert config is not None
        if drop is not None:
            del config[drop]
        with RecordingWriter(dst, config=config) as w:
            done = 0
            for entry, data in rec.encoded_entries():
                w.write_encoded(entry.topic, data)
                done += entry.topic == "/rounds"
                if done == rounds:
                    break


def _resume(run, capsys, quiet: bool = True) -> tuple[dict, str]:
    """The resumed run's results and what it wrote to stderr."""
    capsys.readouterr()
    assert main(["tournament", "--resume", str(run), *(["-q"] if quiet else [])]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return json.loads((run / "results.json").read_text()), err


def test_probe_is_the_surrogates_reward_and_a_resume_measures_it_again(
    ray_session, tmp_path, capsys
):
    from harness.tournament.run import run_tournament

    cfg = TournamentConfig.fast(
        expert_strategies=("best", "fixed"),
        learner_strategies=("accept-all", "paper"),
        rounds=3,
        probe_episodes=4,
        max_active=1,
        references=False,
    )
    run_tournament(cfg, progress=False, out_dir=tmp_path / "full")
    full = json.loads((tmp_path / "full" / "results.json").read_text())
    best = [m for m in full["matches"] if m["expert"] == "best"]
    assert len(best) == 2 and best[0]["probe"] == best[1]["probe"]
    assert not any("probe" in m for m in full["matches"] if m["expert"] != "best")
    probe = best[0]["probe"]
    arms = [(float(s), a) for s, a in probe["arms"]]
    assert arms == [(s, a) for s in (0.54, 0.81) for a in cfg.expert_attacks]

    # the reported rewards are the probe of seed 0, measured again here in this process
    acfg = cfg.actor_config()
    from components.experts import load_expert
    from components.learner import DefendedLearner

    expert = load_expert(cfg.expert)
    pool, model, scale = clean_pool(expert, 0, acfg)
    fitted: dict = {}

    def attack_of(name):
        return fitted_attack(name, expert, model, scale, acfg, 0, fitted)

    # the default surrogate: Algorithm 1 on a trusted set of the attacker's own
    assert cfg.probe_learner == "algorithm-1" and cfg.probe_demos >= len(pool)
    surrogate = DefendedLearner(attacker_set(expert, 0, cfg.n_trusted), acfg.learner, seed=0)
    want = probe_arms(pool, attack_of, arms, 0, acfg, cfg.probe_episodes, cfg.env, surrogate)
    assert probe["surrogate_reward"] == want
    report = (tmp_path / "full" / "report.md").read_text()
    assert "best response's probe" in report
    # the run names where it was measured
    assert full["platform"]["packages"]["torch"] and full["platform"]["cpu_model"] in report

    # interrupted after 5 of its 12 rounds (one match at a time: the best matches come
    # first, so the cut falls inside the second of them), resumed: the same numbers
    run = tmp_path / "cut"
    run.mkdir()
    _cut(tmp_path / "full" / "tournament.mcap", run / "tournament.mcap", 5)
    res, err = _resume(run, capsys, quiet=False)
    assert res["resumed_rounds"] == 5
    assert comparable(res) == comparable(full)
    # the probe says what it measures, shows its progress over the seeds, and its time
    assert re.search(r"best response: probing \d+ arms on a surrogate learner, seeds 0\n", err)
    assert "probe:" in err and "best response: probed in" in err


def test_a_recording_made_before_the_probe_resumes_without_one(ray_session, tmp_path, capsys):
    """Such a recording's configuration has no ``probe_episodes``: its best response started
    uniform, and the resume must replay that, not probe."""
    from harness.tournament.run import run_tournament

    cfg = TournamentConfig.fast(
        expert_strategies=("best",),
        learner_strategies=("accept-all",),
        rounds=3,
        probe_episodes=0,
        references=False,
    )
    run_tournament(cfg, progress=False, out_dir=tmp_path / "full")
    full = json.loads((tmp_path / "full" / "results.json").read_text())
    assert "probe" not in full["matches"][0]
    run = tmp_path / "old"
    run.mkdir()
    _cut(tmp_path / "full" / "tournament.mcap", run / "tournament.mcap", 2, drop="probe_episodes")
    res, _ = _resume(run, capsys)
    assert res["resumed_rounds"] == 2 and res["config"]["probe_episodes"] == 0
    assert comparable(res) == comparable(full)


def test_the_probe_learns_from_the_first_rounds_trajectories(ray_session):
    """``probe_demos``: the surrogate learns from the trajectories the expert sends first
    (round 0's batch, before modification), not from the whole pool."""
    import ray

    from components.experts import load_expert
    from components.learner import DefendedLearner
    from harness.distributed.actors import ExpertActor

    cfg = TournamentConfig.fast(probe_episodes=2, expert_attacks=("reward-gradient",))
    acfg = cfg.actor_config()
    actor = ExpertActor.remote(acfg)
    ready = actor.setup.remote(0)
    arms = [(0.81, "reward-gradient")]
    got = ray.get(actor.probe.remote(arms, 2, cfg.env, "algorithm-1", cfg.n_demos, ready=ready))
    demos, _ = actor.batch.options(num_returns=2).remote(0, 0.0, ready=ready)
    first = ray.get(demos)  # sigma 0: round 0's trajectories as they are in the pool
    expert = load_expert(cfg.expert)
    pool, model, scale = clean_pool(expert, 0, acfg)
    ids = {t.id for t in first}
    subset = [t for t in pool if t.id in ids]
    assert len(subset) == cfg.n_demos < len(pool)
    fitted: dict = {}

    def attack_of(name):
        return fitted_attack(name, expert, model, scale, acfg, 0, fitted)

    surrogate = DefendedLearner(attacker_set(expert, 0, cfg.n_trusted), acfg.learner, seed=0)
    assert got == probe_arms(subset, attack_of, arms, 0, acfg, 2, cfg.env, surrogate)
    ray.kill(actor)
