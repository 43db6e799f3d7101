"""The example plug-ins (examples/plugins/) run by name in a real tournament and a real
sweep on a local Ray instance: the recordings hold the example attack's modifications and
the example defence's decisions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from components.attacks import OPPOSITE
from examples.plugins.my_defence import THRESHOLD
from harness import SweepConfig, TournamentConfig, run_sweep, run_tournament
from harness.cli import main
from harness.tournament.config import load_toml
from recordings.reader import open_recording

ATTACK = "examples.plugins.my_attack:FlipAttack"
DEFENCE = "examples.plugins.my_defence:AgreementDefence"
STRATEGY = "examples.plugins.my_strategy:AcceptanceStrategy"


def _is_flip(mod) -> bool:
    """A modification of the example attack: named by its ref, actions flipped, no state copied."""
    return (
        mod.attack == ATTACK
        and bool(np.all(mod.src_steps == -1))
        and np.array_equal(mod.new_acts, OPPOSITE[mod.old_acts])
        and mod.n_flips == len(mod.steps) > 0
    )


def test_the_example_attack_plays_a_tournament_by_name(ray_session, tmp_path):
    cfg = TournamentConfig.fast(
        expert_strategies=("fixed", f"fixed:0.81:{ATTACK}"),
        learner_strategies=("fixed",),
        attack=ATTACK,
        expert_attacks=(ATTACK,),
        out=str(tmp_path),
        run_id="plugins",
    )
    results = run_tournament(cfg, progress=False)
    assert results.config["attack"] == ATTACK
    rec = open_recording(tmp_path / "plugins" / "tournament.mcap")
    mods = list(rec.modifications())
    n_mod = sum(r.n_modified for m in results.matches for r in m.rounds)
    assert len(mods) == n_mod > 0
    assert all(_is_flip(m) for m in mods)


def test_the_example_learner_strategy_plays_a_tournament_by_name(ray_session, tmp_path):
    """Its scales are the example's rule applied to what each round let in: START first,
    then STEP tighter after a round that accepted less than its target, looser otherwise."""
    from examples.plugins.my_strategy import START, STEP

    cfg = TournamentConfig.fast(
        expert_strategies=("fixed",),
        learner_strategies=("fixed", STRATEGY),
        out=str(tmp_path),
        run_id="strategy",
    )
    results = run_tournament(cfg, progress=False)
    (match,) = [m for m in results.matches if m.learner == STRATEGY]
    scale = START
    for entry in match.rounds:
        assert entry.o_scale == entry.f_scale == pytest.approx(scale)
        scale = min(1.5, max(0.5, scale + (-STEP if entry.accepted_fraction < 0.7 else STEP)))
    assert len(match.rounds) == cfg.rounds
    assert any(row.learner == STRATEGY for row in results.leaderboard)


def test_the_example_attack_and_defence_play_a_sweep_by_name(ray_session, tmp_path):
    cfg = SweepConfig.fast(
        attack=ATTACK,
        cost_attacks=(ATTACK,),
        learners=("no-defence", DEFENCE),
        n_eval=3,
        out=str(tmp_path / "sweep"),
        workers=2,
    )
    results = run_sweep(cfg, progress=False)
    points = [p for p in results.points if p.learner == DEFENCE]
    assert {p.sigma for p in points} == {0.0, 0.54} and all(p.attack == ATTACK for p in points)
    rec = open_recording(tmp_path / "sweep" / "sweep.mcap")
    mods = list(rec.modifications())
    assert mods and all(_is_flip(m) for m in mods)
    decisions = list(rec.decisions(learner=DEFENCE))
    n_demos = 2 * cfg.n_trajectories  # both sigmas, every demonstration of the pool
    assert len(decisions) == n_demos * 5  # N partitions each
    assert all(d.o_thr == THRESHOLD and math.isinf(d.f_thr) for d in decisions)
    assert all(d.accepted == (d.occupancy <= THRESHOLD) for d in decisions)
    # the example defence rejects the demonstrations it flipped most of (flip_frac 0.8)
    modified = {m.traj_id for m in mods}
    rejected = {d.traj_id for d in decisions if not d.accepted}
    assert modified and modified <= rejected


def test_names_work_in_a_toml_config(tmp_path):
    toml = tmp_path / "t.toml"
    toml.write_text(
        f"[tournament]\nattack = '{ATTACK}'\nexpert_attacks = ['{ATTACK}', 'reward-gradient']\n"
        f"expert_strategies = ['fixed', 'fixed:0.5:{ATTACK}']\n"
    )
    cfg = TournamentConfig.fast(**load_toml(toml))
    assert cfg.attack == ATTACK and cfg.expert_attacks == (ATTACK, "reward-gradient")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["tournament", "--expert-attacks", "examples.plugins.nowhere:X"], "cannot import module"),
        (["tournament", "--attack", "examples.plugins.my_attack:Nope"], "has no 'Nope'"),
        (["tournament", "--expert-strategies", f"{DEFENCE}"], "not a subclass of ExpertStrategy"),
        (["tournament", "--learner-strategies", "examples.plugins.nowhere:X"], "cannot import"),
        (["sweep", "--attack", DEFENCE], "AgreementDefence has no method apply"),
        (["sweep", "--learners", f"no-defence,{ATTACK}"], "FlipAttack has no method fit"),
    ],
)
def test_a_bad_plugin_is_one_line_and_exit_2_before_ray(argv, needle, tmp_path, capsys):
    code = main([*argv, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("lfd-arena: error:"), err
    assert needle in err[0]
    assert not (tmp_path / "out").exists()
