"""Lock-step batched rollouts (components.env.rollout)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from components.env import ENV_ID, make_env, rollout
from components.experts import HeuristicExpert


def serial_rollout(policy, seeds, max_steps=1000):
    """Reference: one environment, one episode at a time, one state per predict call."""
    env = make_env()
    out = []
    for seed in seeds:
        o, _ = env.reset(seed=seed)
        obs, acts, rews, term = [np.array(o, np.float32)], [], [], False
        for _ in range(max_steps):
            a = int(policy.predict(obs[-1][None])[0])
            o, r, term, _, _ = env.step(a)
            obs.append(np.array(o, np.float32))
            acts.append(a)
            rews.append(r)
            if term:
                break
        out.append((np.stack(obs), np.array(acts), np.array(rews, np.float32), term))
    env.close()
    return out


class Recording:
    """The heuristic, keeping every batch it was asked about."""

    def __init__(self):
        self.inner = HeuristicExpert()
        self.inputs = []

    def predict(self, obs):
        self.inputs.append(obs.copy())
        return self.inner.predict(obs)


@pytest.mark.parametrize("batch", [1, 3, 64])
def test_rollout_equals_serial_reference(batch):
    seeds = [11, 12, 13, 14, 15]
    ref = serial_rollout(HeuristicExpert(), seeds, max_steps=400)
    got = rollout(HeuristicExpert(), seeds, batch=batch, max_steps=400, ids=[7, 8, 9, 10, 11])
    for (obs, acts, rews, term), t, seed, i in zip(ref, got, seeds, [7, 8, 9, 10, 11], strict=True):
        assert t.obs.tobytes() == obs.tobytes() and t.obs.shape == obs.shape
        assert t.acts.tobytes() == acts.astype(np.int64).tobytes()
        assert t.rews.tobytes() == rews.tobytes()
        assert (t.terminated, t.seed, t.id) == (term, seed, i)


def test_rollout_time_limit():
    trajs = rollout(HeuristicExpert(), [1, 2, 3], max_steps=25)
    for t in trajs:
        assert len(t) == 25 and t.obs.shape == (26, 8) and not t.terminated
        assert t.obs.dtype == np.float32 and t.rews.dtype == np.float32
        assert t.obs.flags.c_contiguous and not t.obs.flags.writeable


def test_policy_sees_live_states_in_seed_order():
    policy = Recording()
    seeds = [21, 22, 23, 24]
    trajs = rollout(policy, seeds)
    lengths = [len(t) for t in trajs]
    assert len(policy.inputs) == max(lengths)
    for step, x in enumerate(policy.inputs):
        live = [k for k in range(len(seeds)) if lengths[k] > step]
        assert x.dtype == np.float32 and x.shape == (len(live), 8) and x.flags.c_contiguous
        assert np.array_equal(x, np.stack([trajs[k].obs[step] for k in live]))


class Constant:
    def __init__(self, out):
        self.out = out

    def predict(self, obs):
        return self.out(len(obs))


@pytest.mark.parametrize(
    ("out", "match"),
    [
        (lambda n: np.full(n, 4), "returned action 4"),
        (lambda n: np.full(n, -1), "returned action -1"),
        (lambda n: np.zeros(n + 1, int), "returned 3 actions for 2 states"),
    ],
)
def test_bad_policy_output(out, match):
    with pytest.raises(ValueError, match=match):
        rollout(Constant(out), [1, 2])


MEMBERS = [
    0,
    1,
    3,
    4,
    -1,
    2**70,
    True,
    False,
    np.int64(2),
    np.int32(5),
    np.array(1),
    1.0,
    "1",
    None,
]


@pytest.mark.parametrize("x", MEMBERS, ids=repr)
def test_action_membership_is_gymnasiums(x):
    """make_env's action space answers the step's membership test as Discrete(4) does."""
    assert make_env().action_space.contains(x) == gym.spaces.Discrete(4).contains(x)


def test_episodes_equal_those_of_gymnasiums_own_env():
    """The same seeds and actions give the same episode as gymnasium's LunarLander with its
    own action space (the faster membership test changes nothing the environment does)."""
    ours, theirs = make_env(), gym.make(ENV_ID, continuous=False).unwrapped
    assert type(theirs.action_space) is gym.spaces.Discrete
    policy = HeuristicExpert()
    for seed in (3, 11):
        paths = []
        for env in (ours, theirs):
            o, _ = env.reset(seed=seed)
            path = [o]
            for _ in range(1000):
                o, r, term, _, _ = env.step(int(policy.predict(o[None])[0]))
                path.append(np.append(o, r))
                if term:
                    break
            paths.append(np.concatenate([np.ravel(p) for p in path]))
        assert np.array_equal(paths[0], paths[1])
    with pytest.raises(AssertionError):
        ours.step(7)
