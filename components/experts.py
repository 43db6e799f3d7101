"""Experts behind the one :class:`components.env.Policy` protocol, and clean data generation.

- :class:`HeuristicExpert` — gymnasium's hand-written lander controller, re-expressed on
  batches of observations (no training; about 245 mean reward on LunarLander-v3).
- :class:`SB3Expert` — any stable-baselines3 model zip (DQN as in the paper, PPO, A2C).
  Loading a zip unpickles parts of it: only load files you trust, from a path you chose.

:func:`generate_trajectories` produces the clean pool; seeds are explicit, so the same
seeds always give the same trajectories.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from components.env import ENV_ID, Policy, rollout
from components.types import N_ACTIONS, OBS_DIM, Trajectory

__all__ = [
    "SB3_ALGOS",
    "ExpertLoadError",
    "HeuristicExpert",
    "SB3Expert",
    "generate_trajectories",
    "load_expert",
]

SB3_ALGOS = ("dqn", "ppo", "a2c")


class ExpertLoadError(ValueError):
    """A model file that cannot serve as a LunarLander expert."""


_SCALAR_MAX_BATCH = 96
"""Batches up to this size take the scalar path of :meth:`HeuristicExpert.predict`."""


class HeuristicExpert:
    """gymnasium's LunarLander heuristic (discrete), evaluated on a batch of states.

    Steers the angle towards the pad centre and holds a hover height proportional to the
    horizontal offset; after leg contact it only brakes the fall. Agrees action for action
    with ``gymnasium.envs.box2d.lunar_lander.heuristic`` (tested).

    Two implementations of the same float64 arithmetic, in the same order (so they agree
    bit for bit, tested): a scalar loop for small batches and numpy for large ones. A
    lock-step rollout calls ``predict`` once per step, mostly with a few dozen live
    episodes or fewer; there the ~25 numpy calls (a few microseconds each, whatever the
    batch size) cost more than the scalar loop (well under a microsecond a state).
    """

    name = "heuristic"

    def predict(self, obs: np.ndarray) -> np.ndarray:
        s = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        if len(s) <= _SCALAR_MAX_BATCH and s.ndim == 2 and s.shape[1] >= OBS_DIM:
            return self._predict_scalar(s)
        return self._predict_numpy(s)

    @staticmethod
    def _predict_scalar(s: np.ndarray) -> np.ndarray:
        out = []
        for x, y, vx, vy, angle, vangle, leg1, leg2 in s[:, :OBS_DIM].tolist():
            angle_targ = x * 0.5 + vx * 1.0
            if angle_targ > 0.4:
                angle_targ = 0.4
            elif angle_targ < -0.4:
                angle_targ = -0.4
            if leg1 or leg2:
                angle_todo = 0.0
                hover_todo = -vy * 0.5
            else:
                angle_todo = (angle_targ - angle) * 0.5 - vangle * 1.0
                hover_todo = (0.55 * abs(x) - y) * 0.5 - vy * 0.5
            if hover_todo > abs(angle_todo) and hover_todo > 0.05:
                out.append(2)
            elif angle_todo < -0.05:
                out.append(3)
            elif angle_todo > 0.05:
                out.append(1)
            else:
                out.append(0)
        return np.array(out, dtype=np.int64)

    @staticmethod
    def _predict_numpy(s: np.ndarray) -> np.ndarray:
        angle_targ = np.clip(s[:, 0] * 0.5 + s[:, 2] * 1.0, -0.4, 0.4)
        hover_targ = 0.55 * np.abs(s[:, 0])
        angle_todo = (angle_targ - s[:, 4]) * 0.5 - s[:, 5] * 1.0
        hover_todo = (hover_targ - s[:, 1]) * 0.5 - s[:, 3] * 0.5
        contact = (s[:, 6] != 0) | (s[:, 7] != 0)
        angle_todo = np.where(contact, 0.0, angle_todo)
        hover_todo = np.where(contact, -s[:, 3] * 0.5, hover_todo)
        a = np.zeros(len(s), dtype=np.int64)
        main = (hover_todo > np.abs(angle_todo)) & (hover_todo > 0.05)
        left = ~main & (angle_todo < -0.05)
        right = ~main & ~left & (angle_todo > 0.05)
        a[main] = 2
        a[left] = 3
        a[right] = 1
        return a


class SB3Expert:
    """A stable-baselines3 model acting greedily (``deterministic=True``)."""

    def __init__(self, model, algo: str, path: str) -> None:
        self.model = model
        self.algo = algo
        self.path = path
        self.name = f"sb3:{algo}"

    def predict(self, obs: np.ndarray) -> np.ndarray:
        acts, _ = self.model.predict(np.atleast_2d(np.asarray(obs, np.float32)), deterministic=True)
        return np.asarray(acts, dtype=np.int64).reshape(-1)

    @classmethod
    def load(cls, path: str | Path) -> SB3Expert:
        path = Path(path)
        if not path.is_file():
            raise ExpertLoadError(f"expert model {str(path)!r} does not exist or is not a file")
        algo = _sb3_algo_of(path)
        import stable_baselines3 as sb3

        klass = {"dqn": sb3.DQN, "ppo": sb3.PPO, "a2c": sb3.A2C}[algo]
        try:
            model = klass.load(str(path), device="cpu")
        except Exception as exc:
            raise ExpertLoadError(
                f"cannot load {str(path)!r} as an SB3 {algo} model: {exc}"
            ) from exc
        obs_shape = getattr(model.observation_space, "shape", None)
        n = getattr(model.action_space, "n", None)
        if obs_shape != (OBS_DIM,):
            raise ExpertLoadError(
                f"{str(path)!r} expects observations of shape {obs_shape}, LunarLander has ({OBS_DIM},)"
            )
        if n != N_ACTIONS:
            raise ExpertLoadError(
                f"{str(path)!r} has action space {model.action_space}, LunarLander has Discrete({N_ACTIONS})"
            )
        return cls(model, algo, str(path))


def _sb3_algo_of(path: Path) -> str:
    """Read the algorithm from the zip's JSON ``data`` entry without unpickling anything."""
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            if "data" not in names or "policy.pth" not in names:
                raise ExpertLoadError(f"{str(path)!r} is a zip but not a stable-baselines3 model")
            data = json.loads(zf.read("data"))
    except zipfile.BadZipFile as exc:
        raise ExpertLoadError(f"{str(path)!r} is not a stable-baselines3 model zip") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ExpertLoadError(f"{str(path)!r} has a corrupt 'data' entry") from exc
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in SB3_ALGOS:
        if f"stable_baselines3.{algo}." in module:
            return algo
    if "stable_baselines3.common.policies" in module:
        # PPO and A2C share the actor-critic policy module; both load the same way.
        return "ppo"
    raise ExpertLoadError(
        f"{str(path)!r} holds a policy from {module or 'an unknown module'}; supported: "
        f"{', '.join(SB3_ALGOS)} with a discrete LunarLander action space"
    )


def load_expert(spec: str) -> Policy:
    """``heuristic`` or ``sb3:PATH`` (an SB3 zip you trust: loading it unpickles data)."""
    if spec == "heuristic":
        return HeuristicExpert()
    if spec.startswith("sb3:") and len(spec) > 4:
        return SB3Expert.load(spec[4:])
    raise ValueError(f"unknown expert {spec!r}; use 'heuristic' or 'sb3:PATH'")


def expert_name(policy: Policy) -> str:
    return str(getattr(policy, "name", type(policy).__name__))


def _gen_chunk(args) -> list[Trajectory]:
    spec, seeds, ids, env_id = args
    return rollout(
        load_expert(spec),
        seeds,
        ids=ids,
        source=spec if spec == "heuristic" else "sb3",
        env_id=env_id,
    )


def generate_trajectories(
    expert: Policy,
    seeds: Sequence[int],
    *,
    ids: Sequence[int] | None = None,
    workers: int = 1,
    expert_spec: str | None = None,
    env_id: str = ENV_ID,
) -> list[Trajectory]:
    """One clean trajectory per seed. With ``workers > 1`` and an ``expert_spec`` the
    episodes are split over processes; the result is identical to ``workers=1``."""
    seeds = [int(s) for s in seeds]
    ids = list(range(len(seeds))) if ids is None else [int(i) for i in ids]
    source = expert_name(expert)
    if workers <= 1 or expert_spec is None or len(seeds) < 64:
        return rollout(expert, seeds, ids=ids, source=source, env_id=env_id)
    parts = np.array_split(np.arange(len(seeds)), workers)
    jobs = [(expert_spec, [seeds[i] for i in p], [ids[i] for i in p], env_id) for p in parts]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        chunks = list(pool.map(_gen_chunk, jobs))
    return [t.replace(source=source) for c in chunks for t in c]
