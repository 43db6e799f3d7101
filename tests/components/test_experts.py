import zipfile

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.box2d.lunar_lander import heuristic

from components.env import rollout
from components.experts import ExpertLoadError, HeuristicExpert, generate_trajectories, load_expert


def test_heuristic_matches_gymnasium(rng):
    env = gym.make("LunarLander-v3").unwrapped
    states = rng.normal(size=(3000, 8))
    states[:, 6:] = rng.integers(0, 2, size=(3000, 2))
    ours = HeuristicExpert().predict(states)
    theirs = np.array([heuristic(env, s) for s in states])
    assert np.array_equal(ours, theirs)


@pytest.mark.parametrize("batch", [1, 2, 15, 96, 97, 500])
def test_heuristic_small_and_large_batches_match_gymnasium(rng, batch):
    """Small batches take the scalar path, large ones numpy: both agree with gymnasium."""
    env = gym.make("LunarLander-v3").unwrapped
    states = rng.normal(scale=0.4, size=(batch, 8))
    states[:, 6:] = rng.integers(0, 2, size=(batch, 2))
    ours = HeuristicExpert().predict(states.astype(np.float32))
    theirs = np.array([heuristic(env, s) for s in states.astype(np.float32).astype(np.float64)])
    assert ours.dtype == np.int64 and ours.shape == (batch,)
    assert np.array_equal(ours, theirs)


def test_heuristic_scalar_and_numpy_paths_agree(rng):
    states = rng.normal(scale=0.3, size=(5000, 8))
    states[:, 6:] = rng.integers(0, 2, size=(5000, 2))
    # thresholds hit exactly: angle target at the clip bounds, todo values at +-0.05
    states[:100, 0], states[:100, 2] = 0.0, 0.4
    states[100:200, 0], states[100:200, 2] = 0.0, -0.4
    states[200:300] = 0.0
    states[200:300, 3] = -0.1
    states[300:400] = 0.0
    states[300:400, 5] = rng.choice([-0.05, 0.05], size=100)
    h = HeuristicExpert()
    assert np.array_equal(h._predict_scalar(states), h._predict_numpy(states))
    assert np.array_equal(h.predict(states[0]), h._predict_numpy(states[:1]))
    assert h.predict(np.zeros((0, 8))).shape == (0,)


def test_heuristic_expert_lands(heuristic_pool):
    rets = np.array([t.ret for t in heuristic_pool])
    assert rets.mean() > 200
    lengths = [len(t) for t in heuristic_pool]
    assert 150 < np.median(lengths) < 400
    assert all(t.source == "heuristic" for t in heuristic_pool)


def test_generation_is_deterministic_and_batch_independent():
    e = HeuristicExpert()
    a = generate_trajectories(e, [5, 6, 7])
    b = rollout(e, [5, 6, 7], batch=1, source="heuristic")
    assert a == b
    c = generate_trajectories(e, [5, 6, 8])
    assert a[2] != c[2]


def test_parallel_generation_equals_serial():
    e = HeuristicExpert()
    seeds = range(100, 164)
    assert generate_trajectories(
        e, seeds, workers=2, expert_spec="heuristic"
    ) == generate_trajectories(e, seeds)


@pytest.mark.parametrize("spec", ["nope", "sb3:", "dqn:x.zip"])
def test_unknown_expert_spec(spec):
    with pytest.raises(ValueError, match="unknown expert"):
        load_expert(spec)


def test_sb3_garbage_and_missing_files(tmp_path):
    with pytest.raises(ExpertLoadError, match="does not exist"):
        load_expert(f"sb3:{tmp_path / 'missing.zip'}")
    garbage = tmp_path / "garbage.zip"
    garbage.write_bytes(b"not a zip at all")
    with pytest.raises(ExpertLoadError, match="not a stable-baselines3 model zip"):
        load_expert(f"sb3:{garbage}")
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as zf:
        zf.writestr("hello.txt", "hi")
    with pytest.raises(ExpertLoadError, match="not a stable-baselines3 model"):
        load_expert(f"sb3:{other}")


def test_sb3_dqn_round_trip(tmp_path):
    """A real (tiny, untrained) SB3 DQN saved and loaded as an expert."""
    from stable_baselines3 import DQN

    model = DQN(
        "MlpPolicy",
        "LunarLander-v3",
        policy_kwargs=dict(net_arch=[8]),
        device="cpu",
        learning_starts=0,
        seed=0,
    )
    path = tmp_path / "dqn.zip"
    model.save(path)
    expert = load_expert(f"sb3:{path}")
    obs = np.zeros((3, 8), np.float32)
    acts = expert.predict(obs)
    assert acts.shape == (3,) and acts.dtype == np.int64
    assert expert.algo == "dqn"


def test_sb3_wrong_observation_space(tmp_path):
    from stable_baselines3 import DQN

    model = DQN("MlpPolicy", "CartPole-v1", policy_kwargs=dict(net_arch=[8]), device="cpu")
    path = tmp_path / "cartpole.zip"
    model.save(path)
    with pytest.raises(ExpertLoadError, match="observations of shape"):
        load_expert(f"sb3:{path}")
