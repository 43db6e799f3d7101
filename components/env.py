"""The LunarLander-v3 environment (discrete actions), seeding and batched rollouts.

Rollouts step several environments in lock-step so that a policy answers one batched
``predict`` call per step instead of one call per environment: for torch policies this is
what keeps evaluation close to the raw environment step rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from components.types import N_ACTIONS, OBS_DIM, Trajectory

__all__ = [
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "SUPPORTED_ENVS",
    "Policy",
    "make_env",
    "obs_to_world",
    "rollout",
    "terrain",
]

ENV_ID = "LunarLander-v3"
SUPPORTED_ENVS = (ENV_ID,)
MAX_EPISODE_STEPS = 1000
"""gymnasium's time limit for LunarLander."""


@runtime_checkable
class Policy(Protocol):
    """Anything that acts: experts, learned policies, SB3 models wrapped by us.

    ``predict`` takes a batch of observations of shape (B, 8) and returns int64 actions of
    shape (B,). It must be deterministic for a given input.
    """

    def predict(self, obs: np.ndarray) -> np.ndarray: ...


def check_env_id(env_id: str) -> str:
    if env_id not in SUPPORTED_ENVS:
        raise ValueError(f"unknown environment {env_id!r}; supported: {', '.join(SUPPORTED_ENVS)}")
    return env_id


class _Actions(gym.spaces.Discrete):
    """LunarLander's ``Discrete(4)`` whose membership test answers a Python int directly.

    The environment asserts ``action_space.contains(action)`` on every step; gymnasium's
    test builds numpy scalars for it, about a tenth of a step's time. The answer is the
    same for every input: an int is a member when it is one of the n actions, anything else
    goes to gymnasium's test."""

    def contains(self, x: Any) -> bool:
        if type(x) is int:
            return 0 <= x < int(self.n)
        return super().contains(x)


def make_env(env_id: str = ENV_ID) -> gym.Env:
    """The raw (unwrapped) discrete LunarLander; time limit applied by :func:`rollout`."""
    check_env_id(env_id)
    env = gym.make(env_id, continuous=False).unwrapped
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete) and int(space.start) == 0:
        env.action_space = _Actions(int(space.n), seed=None)
    return env


def terrain(seed: int, env_id: str = ENV_ID) -> dict[str, np.ndarray | float]:
    """Ground line and landing pad of the episode reset with ``seed``, in world coordinates.

    The landing pad is the same for every seed; the ground around it is random.
    """
    env = make_env(env_id)
    env.reset(seed=int(seed))
    lander: Any = env  # LunarLander's own attributes: the terrain of the reset
    polys = lander.sky_polys
    xs = [p[0][0] for p in polys] + [polys[-1][1][0]]
    ys = [p[0][1] for p in polys] + [polys[-1][1][1]]
    out: dict[str, np.ndarray | float] = {
        "ground_x": np.array(xs),
        "ground_y": np.array(ys),
        "pad_x1": float(lander.helipad_x1),
        "pad_x2": float(lander.helipad_x2),
        "pad_y": float(lander.helipad_y),
    }
    env.close()
    return out


def obs_to_world(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map the observation's normalised lander position back to world coordinates."""
    from gymnasium.envs.box2d import lunar_lander as ll

    w = ll.VIEWPORT_W / ll.SCALE
    h = ll.VIEWPORT_H / ll.SCALE
    return x * (w / 2) + w / 2, y * (h / 2) + h / 4 + ll.LEG_DOWN / ll.SCALE


def rollout(
    policy: Policy,
    seeds: Sequence[int],
    *,
    source: str = "policy",
    ids: Sequence[int] | None = None,
    max_steps: int = MAX_EPISODE_STEPS,
    batch: int = 64,
    env_id: str = ENV_ID,
) -> list[Trajectory]:
    """Run one episode per seed, ``batch`` environments at a time, and return trajectories.

    The result depends only on the policy and the seeds, not on ``batch``.
    """
    seeds = [int(s) for s in seeds]
    ids = list(range(len(seeds))) if ids is None else [int(i) for i in ids]
    if len(ids) != len(seeds):
        raise ValueError(f"need one id per seed, got {len(ids)} ids and {len(seeds)} seeds")
    out: list[Trajectory] = []
    envs = [make_env(env_id) for _ in range(min(batch, max(1, len(seeds))))]
    try:
        for lo in range(0, len(seeds), len(envs)):
            chunk = list(range(lo, min(lo + len(envs), len(seeds))))
            out.extend(
                _rollout_chunk(
                    policy,
                    envs,
                    [seeds[i] for i in chunk],
                    [ids[i] for i in chunk],
                    source,
                    max_steps,
                )
            )
    finally:
        for env in envs:
            env.close()
    return out


def _rollout_chunk(policy, envs, seeds, ids, source, max_steps) -> list[Trajectory]:
    """One episode per seed on ``envs[k]``, all stepped in lock-step.

    Every live episode is at the same step ``t``, so one (max_steps + 1, n, 8) array holds
    all observations (episode k's t-th one is ``obs[t, k]``; pages of the ``np.empty``
    buffers are only touched as episodes get that far) and the per-step work is a few
    stores, with no per-step allocation beyond the policy's input ``obs[t, alive]``: a
    fresh float32 (B, 8) array of the live episodes in seed order. Which states are
    batched together therefore depends only on the seeds and ``len(envs)``.
    """
    n = len(seeds)
    obs = np.empty((max_steps + 1, n, OBS_DIM), dtype=np.float32)
    acts = np.empty((max_steps, n), dtype=np.int64)
    rews = np.empty((max_steps, n), dtype=np.float64)
    steps = [max_steps] * n  # episode lengths; max_steps unless terminated earlier
    terminated = [False] * n
    for k in range(n):
        o, _ = envs[k].reset(seed=seeds[k])
        obs[0, k] = o
    alive = list(range(n))
    alive_idx = np.arange(n)  # alive as an index array, rebuilt only when an episode ends
    for t in range(max_steps):
        if not alive:
            break
        a_t = np.asarray(policy.predict(obs[t][alive_idx]), dtype=np.int64).reshape(-1)
        if len(a_t) != len(alive):
            raise ValueError(f"policy returned {len(a_t)} actions for {len(alive)} states")
        acts[t, alive_idx] = a_t
        obs_next = obs[t + 1]
        rews_t = rews[t]
        still = []
        for a, k in zip(a_t.tolist(), alive, strict=True):
            if not 0 <= a < N_ACTIONS:
                raise ValueError(f"policy returned action {a}, expected 0..{N_ACTIONS - 1}")
            o, r, term, _trunc, _ = envs[k].step(a)
            obs_next[k] = o
            rews_t[k] = r
            if term:
                terminated[k] = True
                steps[k] = t + 1
            else:
                still.append(k)
        if len(still) != len(alive):
            alive_idx = np.array(still, dtype=np.intp)
        alive = still
    return [
        Trajectory(
            obs=obs[: steps[k] + 1, k],
            acts=acts[: steps[k], k],
            rews=rews[: steps[k], k],
            id=ids[k],
            seed=seeds[k],
            source=source,
            terminated=terminated[k],
        )
        for k in range(n)
    ]
