"""The held-out guard (components.guard) on real LunarLander trajectories: it keeps the
policy that takes the held-out expert's actions at least as often, and falls back to T_C
alone when the filtered policy learned wrong actions."""

from __future__ import annotations

import numpy as np
import pytest

from components.experts import HeuristicExpert
from components.guard import GUARD_HOLDOUT, check_held_out, reject_all, split_trusted
from components.learner import DefendedLearner
from components.policies import stack_transitions
from components.training import train_bc
from components.types import Verdict
from tests.components.helpers import FAST


class _Constant:
    def __init__(self, action: int) -> None:
        self.action = action

    def predict(self, obs):
        return np.full(len(np.atleast_2d(obs)), self.action, np.int64)


def test_the_split_holds_out_the_last_trajectories(trusted):
    fit, held = split_trusted(trusted)
    assert len(held) == GUARD_HOLDOUT and fit + held == list(trusted)
    with pytest.raises(ValueError, match="needs at least one more"):
        split_trusted(trusted[:2], 2)
    with pytest.raises(ValueError):
        split_trusted(trusted, 0)


def test_the_expert_beats_a_constant_policy_on_held_out_steps(trusted):
    """The expert's own policy takes every recorded action: it is kept over a policy that
    always fires the main engine, and the constant one is not kept over the expert."""
    _, held = split_trusted(trusted)
    expert = HeuristicExpert()
    kept = check_held_out(expert, _Constant(2), held)
    assert kept.filtered == 1.0 and kept.trusted < 1.0 and kept.keep
    assert not check_held_out(_Constant(2), expert, held).keep
    # a tie keeps the filtered policy (it is no worse)
    assert check_held_out(expert, expert, held).keep


def test_a_policy_cloned_from_relabelled_demonstrations_is_caught(trusted, heuristic_pool):
    """BC on demonstrations whose actions are all overwritten with one wrong action agrees
    with the held-out expert less often than T_C's own policy: the guard falls back."""
    fit, held = split_trusted(trusted)
    small = DefendedLearner(fit, FAST, seed=0)
    poisoned = [t.replace(acts=np.full(len(t), 0, np.int64)) for t in heuristic_pool[10:30]]
    obs, acts, w = stack_transitions(poisoned)
    bad = train_bc(obs, acts, w, seed=0, epochs=FAST.epochs, min_updates=FAST.min_updates)
    verdict = check_held_out(bad, small.policy, held)
    assert verdict.filtered < verdict.trusted and not verdict.keep
    # the same BC on clean demonstrations is kept
    obs, acts, w = stack_transitions(list(heuristic_pool[10:30]))
    good = train_bc(obs, acts, w, seed=0, epochs=FAST.epochs, min_updates=FAST.min_updates)
    assert check_held_out(good, small.policy, held).keep


def test_falling_back_rejects_every_partition(learner, heuristic_pool):
    decisions = learner.filter(list(heuristic_pool[10:14]))
    assert any(d.accepted for d in decisions)
    out = reject_all(decisions)
    assert len(out) == len(decisions)
    assert all(d.verdict is Verdict.REJECT and d.beta == 0.0 for d in out)
    assert [(d.traj_id, d.partition) for d in out] == [(d.traj_id, d.partition) for d in decisions]
