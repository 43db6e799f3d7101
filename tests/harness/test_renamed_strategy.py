"""The learner strategy ``no-defence`` renamed ``accept-all``: the matches' random streams are
the ones of before the rename, a match resumed from a recording made before it keeps the old
name, and the old name in a configuration is mapped (with one line on stderr)."""

from __future__ import annotations

import numpy as np
import pytest

from components.strategies import LEARNER_STRATEGIES, RENAMED_LEARNER_STRATEGIES, AcceptAll
from components.strategies import make_learner_strategy as make
from harness.cli import build_parser
from harness.cli.tournament import config_from_args
from harness.tournament.config import TournamentConfig, load_toml
from harness.tournament.game import REFERENCE_LEARNER, RNG_NAMES, Match, _tag, match_id, rng_key

NOTE = "lfd-arena: learner strategy 'no-defence' is now called 'accept-all'"


def test_accept_all_is_the_strategy_formerly_called_no_defence():
    assert RENAMED_LEARNER_STRATEGIES == {"no-defence": "accept-all"}
    assert LEARNER_STRATEGIES["accept-all"] is AcceptAll and "no-defence" not in LEARNER_STRATEGIES
    assert REFERENCE_LEARNER == "accept-all"
    with pytest.raises(ValueError, match="'no-defence' was renamed 'accept-all'"):
        make("no-defence")


def test_every_renamed_strategy_keeps_its_old_random_stream():
    assert RNG_NAMES == {new: old for old, new in RENAMED_LEARNER_STRATEGIES.items()}
    assert rng_key("random", "accept-all", 3) == "random-vs-no-defence-seed3"
    for name in LEARNER_STRATEGIES:
        if name not in RNG_NAMES:
            assert rng_key("exp3", name, 1) == match_id("exp3", name, 1)


# (first three moves, then one integer of the match's generator) of a ``random`` expert's
# match against the learner strategy, as the code before the rename drew them (against
# ``no-defence``, commit 174705e)
BEFORE_THE_RENAME = {
    0: ([0.81, 0.54, 0.54], 803447831),
    1: ([0.27, 0.54, 0.0], 601083935),
}


@pytest.mark.parametrize("seed", sorted(BEFORE_THE_RENAME))
def test_a_match_of_accept_all_draws_what_no_defence_drew(seed):
    cfg = TournamentConfig.fast(expert_strategies=("random",), learner_strategies=("accept-all",))
    m = Match(cfg, "random", "accept-all", seed)
    assert m.id == f"random-vs-accept-all-seed{seed}"
    moves = [m.expert_strategy.move(m.rng)[0] for _ in range(3)]
    assert (moves, int(m.rng.integers(1 << 30))) == BEFORE_THE_RENAME[seed]
    fresh = np.random.default_rng([seed, _tag(f"random-vs-no-defence-seed{seed}")])
    assert Match(cfg, "random", "accept-all", seed).rng.random() == fresh.random()


def test_a_match_resumed_under_the_old_name_keeps_it_and_its_stream():
    cfg = TournamentConfig.fast(expert_strategies=("random",), learner_strategies=("accept-all",))
    new, old = (
        Match(cfg, "random", "accept-all", 0),
        Match(cfg, "random", "accept-all", 0, "no-defence"),
    )
    assert old.id == "random-vs-no-defence-seed0" and old.label == "no-defence"
    assert old.learner_name == new.learner_name == "accept-all"
    assert old.rng.random() == new.rng.random()
    assert old.summary().learner == "accept-all"


def _one_note(capsys) -> None:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(NOTE), err


def test_the_old_name_in_a_config_is_mapped_with_one_line_on_stderr(capsys, tmp_path):
    cfg = TournamentConfig.fast(learner_strategies=("no-defence", "paper"))
    assert cfg.learner_strategies == ("accept-all", "paper")
    _one_note(capsys)
    assert TournamentConfig.from_dict(cfg.to_dict()) == cfg  # mapped once: no note
    assert capsys.readouterr().err == ""
    # a recording's run configuration read back (--resume): lists, as JSON gives them
    back = TournamentConfig.from_dict({**cfg.to_dict(), "learner_strategies": ["no-defence"]})
    assert back.learner_strategies == ("accept-all",)
    _one_note(capsys)
    toml = tmp_path / "t.toml"
    toml.write_text('[tournament]\nlearner_strategies = ["paper", "no-defence"]\n')
    assert TournamentConfig(**load_toml(toml)).learner_strategies == ("paper", "accept-all")
    _one_note(capsys)
    with pytest.raises(ValueError, match="names must be distinct"):
        TournamentConfig(learner_strategies=("no-defence", "accept-all"))


@pytest.mark.parametrize(
    "argv, want",
    [
        (["--fast", "--learner-strategies", "no-defence,paper"], ("accept-all", "paper")),
        (["--preset", "figure3", "--learner-strategies", "no-defence"], ("accept-all",)),
        (["--learner-strategies", "hedge,no-defence"], ("hedge", "accept-all")),
    ],
)
def test_the_old_name_on_the_command_line_is_mapped(argv, want, capsys):
    cfg = config_from_args(build_parser().parse_args(["tournament", *argv]))
    assert cfg.learner_strategies == want
    _one_note(capsys)


def test_presets_name_the_new_strategy(capsys):
    for cfg in (TournamentConfig(), TournamentConfig.fast(), TournamentConfig.figure3()):
        assert "accept-all" in cfg.learner_strategies
    assert capsys.readouterr().err == ""
