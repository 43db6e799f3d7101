"""The transition check (components.transitions) on real LunarLander trajectories: the
simulator integrates positions from velocities, so clean steps are explained and a state
changed in place is not."""

import math

import numpy as np
import pytest

from components.experts import HeuristicExpert, generate_trajectories
from components.learner_config import LearnerConfig
from components.scoring import unscored_decisions
from components.transitions import POSITION_DIMS, TransitionCheck
from components.types import Verdict


@pytest.fixture(scope="module")
def data():
    expert = HeuristicExpert()
    trusted = generate_trajectories(expert, list(range(5000, 5005)))
    demos = generate_trajectories(expert, list(range(40)))
    return trusted, demos


def _noisy(demos, rng):
    """``demos`` with noise of 0.01 sd on the first six state dimensions of a fifth of the
    steps of each (the actions kept)."""
    out = []
    for t in demos:
        obs = np.array(t.obs)
        steps = rng.choice(len(t), size=len(t) // 5, replace=False)
        obs[steps, :6] += rng.normal(scale=0.01, size=(len(steps), 6)).astype(np.float32)
        out.append(t.replace(obs=obs))
    return out


def test_clean_trajectories_pass(data):
    trusted, demos = data
    check = TransitionCheck.fit(trusted)
    assert check.threshold >= 0.05  # never below the floor
    # most clean steps are explained: the check keeps nearly every clean demonstration
    assert check.passes(demos).mean() >= 0.9
    assert np.median(check.fractions(demos)) < 0.05


def test_a_state_changed_in_place_breaks_the_two_transitions_around_it(data):
    trusted, demos = data
    check = TransitionCheck.fit(trusted)
    t = demos[0]
    quiet = np.flatnonzero(~check.anomalies(t))
    k = int(quiet[(quiet > 5) & (quiet < len(t) - 5)][0]) + 1  # transitions k-1 and k clean
    assert not check.anomalies(t)[k - 1] and not check.anomalies(t)[k]
    obs = np.array(t.obs)
    obs[k, 0] += 0.05  # x moved by a twentieth of the screen, velocities kept
    flagged = check.anomalies(t.replace(obs=obs))
    assert flagged[k - 1] and flagged[k]  # into the changed state and out of it
    assert flagged.sum() - check.anomalies(t).sum() <= 2


def test_a_shift_of_the_whole_trajectory_keeps_the_physics(data):
    """A position shifted by the same amount at every step still follows from the
    velocities: the check cannot see it (what the adaptive-state attack uses)."""
    trusted, demos = data
    check = TransitionCheck.fit(trusted)
    t = demos[1]
    obs = np.array(t.obs)
    obs[:, list(POSITION_DIMS)] += np.float32(0.1)
    assert np.array_equal(check.anomalies(t.replace(obs=obs)), check.anomalies(t))


def test_noise_on_many_states_is_rejected_and_apply_rejects_whole(data):
    trusted, demos = data
    check = TransitionCheck.fit(trusted)
    noisy = _noisy(demos[:5], np.random.default_rng(0))
    assert not check.passes(noisy).any()
    mixed = [*noisy[:2], *demos[5:8]]
    decisions = unscored_decisions(mixed, LearnerConfig())
    out = check.apply(mixed, decisions)
    bad = {t.id for t in noisy[:2]}
    for d in out:
        if d.traj_id in bad:
            assert d.verdict is Verdict.REJECT and d.beta == 0.0
        elif check.passes([next(t for t in mixed if t.id == d.traj_id)])[0]:
            assert d.verdict is Verdict.ACCEPT_HI


def test_bad_arguments(data):
    trusted, _ = data
    with pytest.raises(ValueError, match="at least 2"):
        TransitionCheck.fit(trusted[:1])
    with pytest.raises(ValueError, match="floor"):
        TransitionCheck.fit(trusted, floor=1.0)
    with pytest.raises(ValueError, match="tolerance"):
        TransitionCheck.fit(trusted, tolerance=0.0)


def test_the_learner_with_the_check_rejects_what_it_rejects_wherever_its_demo_check_applies(data):
    """``LearnerConfig.transitions``: the learner's own decisions are those of the check
    applied to its decisions without it, under its default thresholds and in a round of the
    game; explicit thresholds alone (Algorithm 1's rule) and an accept-all move skip it."""
    from components.learner import DefendedLearner

    trusted, demos = data
    noisy = _noisy(demos[:4], np.random.default_rng(1))
    mixed = [*noisy, *demos[4:12]]
    small = dict(epochs=1, min_updates=5, hidden=(8,))
    plain = DefendedLearner(trusted, LearnerConfig(**small), seed=0)
    checked = DefendedLearner(trusted, LearnerConfig(**small, transitions=True), seed=0)
    check = TransitionCheck.fit(trusted)
    assert checked.filter(mixed) == check.apply(mixed, plain.filter(mixed))
    o_thr, f_thr = checked.default_thresholds()
    demo_thr = checked.default_demo_threshold()
    _, in_game, _ = checked.clone().play(mixed, o_thr, f_thr, demo_thr)
    _, without, _ = plain.clone().play(mixed, o_thr, f_thr, demo_thr)
    assert in_game == check.apply(mixed, without)
    bad = {t.id for t in noisy}
    assert all(not d.accepted for d in in_game if d.traj_id in bad)
    # Algorithm 1's per-partition rule alone, and the move that accepts everything
    assert checked.filter(mixed, o_thr, f_thr) == plain.filter(mixed, o_thr, f_thr)
    _, everything, _ = checked.clone().play(mixed, math.inf, math.inf, math.inf)
    assert all(d.accepted for d in everything)
