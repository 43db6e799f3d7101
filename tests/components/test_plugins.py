"""Plug-in resolution: ``module:Name`` refs and entry points (a real dist-info on sys.path)
resolve to classes of their kind's interface; a bad name is one line; the built-in names
resolve as before."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from components.adaptive import ALL_ATTACKS, attack_names, check_attack
from components.attacks import CostScale, StateNoiseAttack, make_attack
from components.experts import HeuristicExpert
from components.plugins import (
    ATTACK,
    DEFENCE,
    EXPERT_STRATEGY,
    LEARNER_STRATEGY,
    DefenceContext,
    PluginError,
    build_defence,
    check_fit,
    entry_point_names,
    is_ref,
    load_plugin,
)
from components.policies import PolicyWeights
from components.strategies import (
    ExpertStrategy,
    LearnerStrategy,
    check_expert_strategy,
    check_learner_strategy,
    make_expert_strategy,
    make_learner_strategy,
)
from examples.plugins.my_attack import FlipAttack
from examples.plugins.my_defence import AgreementDefence
from tests.components.helpers import FAST

FLIP = "examples.plugins.my_attack:FlipAttack"
AGREE = "examples.plugins.my_defence:AgreementDefence"

MODULE = '''
"""Plug-ins of a test distribution."""
from components.strategies.base import ExpertStrategy, LearnerStrategy
from examples.plugins.my_attack import FlipAttack as Flip
from examples.plugins.my_defence import AgreementDefence as Agree


class Constant(ExpertStrategy):
    name = "constant"

    def config(self):
        return {}

    def choose(self, rng):
        return 0.25

    def update(self, view):
        pass


class Loose(LearnerStrategy):
    name = "loose"

    def config(self):
        return {}

    def choose(self, rng):
        return (2.0, 2.0)

    def update(self, view):
        pass
'''

ENTRY_POINTS = """
[lfd_arena.attacks]
ep-flip = lfd_arena_test_plugins:Flip
ep-broken = lfd_arena_test_plugins:Missing
[lfd_arena.defences]
ep-agree = lfd_arena_test_plugins:Agree
[lfd_arena.expert_strategies]
ep-constant = lfd_arena_test_plugins:Constant
[lfd_arena.learner_strategies]
ep-loose = lfd_arena_test_plugins:Loose
"""


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """A distribution installed on sys.path: its module and its dist-info's entry points."""
    (tmp_path / "lfd_arena_test_plugins.py").write_text(textwrap.dedent(MODULE))
    info = tmp_path / "lfd_arena_test_plugins-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: lfd-arena-test-plugins\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def _one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text and text
    return text


def test_refs_are_told_from_builtin_names():
    assert is_ref(FLIP) and is_ref("a:B") and is_ref("a.b.c:D.E")
    for name in ("fixed", "fixed:0.54", "fixed:0.81:state-noise", "reward-gradient", "a:b:c"):
        assert not is_ref(name)


def test_a_ref_resolves_to_its_class():
    assert load_plugin(ATTACK, FLIP) is FlipAttack
    assert load_plugin(DEFENCE, AGREE) is AgreementDefence
    check_attack(FLIP)
    ctx = DefenceContext(AGREE, 0, FAST)
    assert isinstance(build_defence(ctx), AgreementDefence)


@pytest.mark.parametrize(
    ("name", "needle"),
    [
        ("examples.plugins.nowhere:X", "cannot import module 'examples.plugins.nowhere'"),
        ("examples.plugins.my_attack:Nope", "module 'examples.plugins.my_attack' has no 'Nope'"),
        ("examples.plugins.my_attack:math", "is a module, not a class"),
        ("examples.plugins.my_defence:AgreementDefence", "AgreementDefence has no method apply"),
        ("nope", "unknown attack 'nope'; choose from reward-gradient"),
    ],
)
def test_a_bad_attack_is_one_line(name, needle):
    with pytest.raises(ValueError) as exc:
        check_attack(name)
    assert needle in _one_line(exc)


def test_a_module_that_fails_to_import_is_one_line(tmp_path, monkeypatch):
    (tmp_path / "lfd_arena_bad_plugin.py").write_text("raise RuntimeError('boom\\nsecond line')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(PluginError) as exc:
        load_plugin(DEFENCE, "lfd_arena_bad_plugin:X")
    assert _one_line(exc) == (
        "learner 'lfd_arena_bad_plugin:X': cannot import module 'lfd_arena_bad_plugin' "
        "(RuntimeError: boom)"
    )


def test_a_strategy_must_subclass_its_base():
    with pytest.raises(ValueError) as exc:
        check_expert_strategy(FLIP)
    assert "FlipAttack is not a subclass of ExpertStrategy" in _one_line(exc)
    with pytest.raises(ValueError) as exc:
        check_learner_strategy("examples.plugins.nowhere:X")
    assert "cannot import module" in _one_line(exc)
    with pytest.raises(ValueError) as exc:
        check_expert_strategy(
            "fixed:0.5:examples.plugins.my_attack:Nope", check_attack=check_attack
        )
    assert "expert strategy 'fixed:0.5:examples.plugins.my_attack:Nope': attack" in _one_line(exc)


def test_entry_points_add_names(installed):
    assert entry_point_names(ATTACK) == ("ep-broken", "ep-flip")
    assert attack_names() == (*ALL_ATTACKS, "ep-broken", "ep-flip")
    check_attack("ep-flip")
    assert load_plugin(ATTACK, "ep-flip") is FlipAttack
    assert load_plugin(DEFENCE, "ep-agree") is AgreementDefence
    assert entry_point_names(EXPERT_STRATEGY) == ("ep-constant",)
    assert entry_point_names(LEARNER_STRATEGY) == ("ep-loose",)
    check_expert_strategy("ep-constant")
    check_learner_strategy("ep-loose")
    s = make_expert_strategy("ep-constant")
    assert isinstance(s, ExpertStrategy) and s.move(np.random.default_rng(0)) == (0.25, None)
    learner = make_learner_strategy("ep-loose")
    assert isinstance(learner, LearnerStrategy) and learner.choose(np.random.default_rng(0)) == (
        2.0,
        2.0,
    )
    check_expert_strategy("fixed:0.5:ep-flip", check_attack=check_attack)
    with pytest.raises(PluginError) as exc:
        check_attack("ep-broken")
    assert "entry point 'lfd_arena_test_plugins:Missing' of lfd_arena.attacks does not load" in (
        _one_line(exc)
    )


def test_an_entry_point_attack_is_built_and_applied(installed, heuristic_pool):
    scale = CostScale.fit(heuristic_pool)
    attack = make_attack("ep-flip", expert=HeuristicExpert(), scale=scale)
    assert isinstance(attack, FlipAttack) and attack.name == "ep-flip"
    demos, mods = attack.apply(heuristic_pool[:10], 0.5, np.random.default_rng(0))
    assert len(demos) == 10 and len(mods) == 5
    assert all(m.attack == "ep-flip" and m.cost > 0 for m in mods)
    assert [t.id for t in demos] == [t.id for t in heuristic_pool[:10]]


def test_builtin_names_build_what_they_did(heuristic_pool):
    scale = CostScale.fit(heuristic_pool)
    attack = make_attack("state-noise", expert=HeuristicExpert(), scale=scale, flip_frac=0.3)
    assert type(attack) is StateNoiseAttack
    for name in ALL_ATTACKS:
        check_attack(name)


def test_the_example_defence_fits(heuristic_pool):
    trusted, demos = heuristic_pool[:5], heuristic_pool[5:15]
    flipped, mods = FlipAttack(_context(heuristic_pool)).apply(demos, 0.5, np.random.default_rng(1))
    defence = build_defence(DefenceContext(AGREE, 0, FAST))
    weights, decisions = check_fit(AGREE, defence.fit(trusted, flipped, np.random.default_rng(0)))
    assert isinstance(weights, PolicyWeights) and len(decisions) == 10 * FAST.n_partitions
    rejected = {d.traj_id for d in decisions if not d.accepted}
    assert rejected == {m.traj_id for m in mods}
    with pytest.raises(PluginError) as exc:
        check_fit(AGREE, (weights, [1]))
    assert "a decision is a int, not a PartitionDecision" in _one_line(exc)
    with pytest.raises(PluginError) as exc:
        check_fit(AGREE, ("w", []))
    assert "not PolicyWeights" in _one_line(exc)


def _context(pool):
    from components.plugins import AttackContext

    return AttackContext(FLIP, HeuristicExpert(), CostScale.fit(pool), None, 0.8, "trajectory", 5)


def test_builtin_variants_are_defences(heuristic_pool):
    """harness.plugins.BuiltinDefence: a built-in sweep variant through the Defence
    interface makes the fit the learner actor makes (the same weights and decisions)."""
    from components.learner import DefendedLearner
    from components.plugins import Defence
    from harness.plugins import BUILTIN_DEFENCES, BuiltinDefence

    trusted, demos = heuristic_pool[:6], heuristic_pool[6:16]
    flipped, _ = FlipAttack(_context(heuristic_pool)).apply(demos, 0.5, np.random.default_rng(1))
    fresh = DefendedLearner(trusted, FAST, seed=3)
    for name, (policy, expected) in {
        "defended": fresh.clone().fit(flipped),
        "partition-rule": fresh.clone().fit(flipped, *fresh.default_thresholds()),
        "trusted-only": (fresh.policy, []),
    }.items():
        defence = BuiltinDefence(DefenceContext(name, 3, FAST))
        assert isinstance(defence, Defence)
        weights, decisions = check_fit(name, defence.fit(trusted, flipped, np.random.default_rng()))
        assert all(
            np.array_equal(a, b)
            for a, b in zip(weights.arrays, policy.weights().arrays, strict=True)  # type: ignore[attr-defined]
        )
        assert list(decisions) == list(expected)
    assert "oracle" not in BUILTIN_DEFENCES and "guarded" not in BUILTIN_DEFENCES
    with pytest.raises(ValueError, match="no built-in defence 'oracle'"):
        BuiltinDefence(DefenceContext("oracle", 0, FAST))
