import dataclasses

import pytest

from harness.config import TournamentConfig, load_toml


def test_defaults_are_valid_and_fast_preset_small():
    cfg = TournamentConfig()
    assert len(cfg.expert_strategies) >= 3 and len(cfg.learner_strategies) >= 3
    assert len(cfg.seeds) >= 2 and cfg.rounds >= 3
    fast = TournamentConfig.fast()
    assert fast.rounds <= cfg.rounds and fast.n_pool < cfg.n_pool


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


@pytest.mark.parametrize("text", ["rounds = true\n", "fixed_sigma = 'a'\n", "reward_only = 1\n",
                                  "seeds = ['a']\n"])
def test_toml_wrong_types(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match="config key"):
        load_toml(p)


def test_missing_config_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_toml(tmp_path / "nope.toml")
