import dataclasses

import pytest

from harness.tournament.config import TournamentConfig, load_toml


def test_defaults_are_valid_and_fast_preset_small():
    cfg = TournamentConfig()
    assert len(cfg.expert_strategies) >= 3 and len(cfg.learner_strategies) >= 3
    # sized for signal: >= 3 seeds (replicates) and >= 8 rounds; a best-response expert
    assert len(cfg.seeds) >= 3 and cfg.rounds >= 8 and "best" in cfg.expert_strategies
    # no demonstration is sent twice in a match
    assert cfg.n_pool >= cfg.rounds * cfg.n_demos
    fast = TournamentConfig.fast()
    assert fast.rounds <= cfg.rounds and fast.n_pool < cfg.n_pool


def test_report_seeds_are_not_development_seeds():
    from harness.tournament.config import DEVELOPMENT_SEEDS

    assert not set(TournamentConfig().seeds) & set(DEVELOPMENT_SEEDS)


def test_figure3_preset_plays_the_table1_sigmas():
    from components.strategies import DEFAULT_SIGMA_GRID, fixed_sigma_of

    cfg = TournamentConfig.figure3()
    assert [fixed_sigma_of(e) for e in cfg.expert_strategies] == list(DEFAULT_SIGMA_GRID)
    assert "accept-all" in cfg.learner_strategies and cfg.references


@pytest.mark.parametrize(
    "kw, needle",
    [
        (dict(n_demos=500), "cannot exceed n_pool"),
        (dict(seeds=()), "at least one seed"),
        (dict(seeds=(1, 1)), "distinct"),
        (dict(flip_frac=0.0), "flip_frac"),
        (dict(run_id="../x"), "plain directory name"),
        (dict(expert="dqn.zip"), "unknown expert"),
        (dict(attack="x"), "unknown attack"),
        (dict(expert_attacks=("x",)), "unknown attack"),
        (dict(probe_learner="dqn"), "probe_learner"),
        (dict(expert_strategies=("fixed:2",)), "sigma"),
        (dict(expert_strategies=("fixed:x",)), "not a sigma"),
        (dict(memory="forever"), "unknown memory"),
        (dict(dagger=-1), "dagger"),
        (dict(probe_episodes=-1), "probe_episodes"),
        (dict(probe_episodes=1001), "probe_episodes"),
        (dict(n_final_eval=0), "n_final_eval"),
        (dict(warm_updates=-1), "warm_updates"),
        (dict(demo_max_rejected=5), "demo_max_rejected"),
        (dict(demo_max_rejected=-2), "demo_max_rejected"),
        (dict(partition_init="x"), "partition_init"),
        (dict(probe_demos=-1), "probe_demos"),
        (dict(expert_strategies=("fixed:0.5:bogus",)), "unknown attack"),
        (dict(learner_strategies=("fixed:0",)), "scale"),
    ],
)
def test_validation(kw, needle):
    with pytest.raises(ValueError, match=needle):
        dataclasses.replace(TournamentConfig(), **kw)


def test_toml_round_trip(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[tournament]\nrounds = 7\nseeds = [3, 4]\nfixed_sigma = 1\nreward_only = true\n")
    vals = load_toml(p)
    assert vals == {"rounds": 7, "seeds": (3, 4), "fixed_sigma": 1.0, "reward_only": True}
    cfg = TournamentConfig(**vals)
    assert cfg.rounds == 7 and cfg.seeds == (3, 4)


@pytest.mark.parametrize(
    "text", ["rounds = true\n", "fixed_sigma = 'a'\n", "reward_only = 1\n", "seeds = ['a']\n"]
)
def test_toml_wrong_types(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match="config key"):
        load_toml(p)


def test_missing_config_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_toml(tmp_path / "nope.toml")


def test_the_best_response_may_search_every_attack_of_the_project():
    """The defence-aware attacks are attacks like the others: a tournament's best response
    may search them (and the sweep runs every learner against them)."""
    from components.adaptive import ADAPTIVE_ATTACKS, ALL_ATTACKS

    cfg = TournamentConfig.fast(expert_attacks=ALL_ATTACKS)
    assert set(ADAPTIVE_ATTACKS) <= set(cfg.expert_attacks)
    with pytest.raises(ValueError, match="unknown attack"):
        TournamentConfig.fast(expert_attacks=("adaptive-nothing",))


def test_the_default_tournament_plays_the_robust_learner_against_every_attack():
    """The learner of the game is the sweep's ``robust`` defence with its pooled start and
    count of rejected partitions; the best response searches every attack of the project
    and probes Algorithm 1 built on the attacker's own trusted set."""
    from components.adaptive import ALL_ATTACKS

    cfg = TournamentConfig()
    assert cfg.expert_attacks == ALL_ATTACKS and cfg.probe_learner == "algorithm-1"
    learner = cfg.actor_config().learner
    assert learner.transitions and learner.partition_init == "pooled"
    assert learner.demo_max_rejected == 1
    assert TournamentConfig(demo_max_rejected=-1).actor_config().learner.demo_max_rejected is None


def test_a_configuration_of_an_older_version_keeps_what_it_played():
    """A key an older recording's configuration lacks takes the value that version played,
    not today's default; a key it has keeps its value."""
    from harness.tournament.config import FORMER_DEFAULTS

    data = TournamentConfig.fast().to_dict()
    for key in FORMER_DEFAULTS:
        del data[key]
    old = TournamentConfig.from_dict(data)
    assert old.probe_episodes == 0 and old.probe_learner == "bc" and old.probe_demos == 0
    assert not old.transitions and old.partition_init == "trusted"
    assert old.actor_config().learner.demo_max_rejected is None
    new = TournamentConfig.fast()
    assert TournamentConfig.from_dict(new.to_dict()) == new
