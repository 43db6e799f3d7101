"""Experts behind the one :class:`components.env.Policy` protocol, and clean data generation.

- :class:`HeuristicExpert` — gymnasium's hand-written lander controller, re-expressed on
  batches of observations (no training; about 245 mean reward on LunarLander-v3).
- :class:`SB3Expert` — a stable-baselines3 DQN/PPO/A2C ``MlpPolicy`` zip (DQN as in the
  paper), read without unpickling anything (``--expert sb3:PATH``,
  :mod:`components.sb3_safe`); a zip it cannot read is refused.
- :class:`SB3UnpickledExpert` — any SB3 DQN/PPO/A2C zip through SB3's own loader
  (``--expert sb3-unpickle:PATH`` or ``--allow-unpickle``), which unpickles parts of the
  zip and so can run code from it: only for files you trust.
- :class:`DatasetExpert` — the episodes of a Minari dataset (``--expert minari:ID_OR_PATH``,
  :mod:`recordings.minari`): the clean pool, T_C and the attacker's own set are drawn from
  them by the match seed instead of rolled out; its policy is the dataset's recorded
  action at a state of the dataset, and it cannot act anywhere else (DAgger labels).

:func:`generate_trajectories` produces the clean pool; seeds are explicit, so the same
seeds always give the same trajectories.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from components.env import ENV_ID, Policy, rollout
from components.sb3_safe import (
    SB3_ALGOS,
    UNPICKLE_HINT,
    ExpertLoadError,
    MlpPolicy,
    load_mlp,
    read_model_json,
    sb3_algo_of,
)
from components.types import N_ACTIONS, OBS_DIM, Trajectory
from recordings.minari import DatasetEpisodes, read_dataset

__all__ = [
    "MINARI_SPEC",
    "SB3_ALGOS",
    "SB3_SPEC",
    "SB3_UNPICKLE_SPEC",
    "UNPICKLE_HINT",
    "DatasetExpert",
    "ExpertLoadError",
    "HeuristicExpert",
    "SB3Expert",
    "SB3UnpickledExpert",
    "WithTrustedDataset",
    "allow_unpickle",
    "dataset_of",
    "generate_trajectories",
    "is_expert_spec",
    "load_actor_expert",
    "load_expert",
    "trusted_source",
]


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
    """A stable-baselines3 DQN/PPO/A2C ``MlpPolicy`` zip acting greedily, read without
    unpickling anything (:func:`components.sb3_safe.load_mlp`): its actions equal SB3's
    ``model.predict(obs, deterministic=True)`` on the same zip (tested). The forward pass
    uses torch's ``linear`` and activation functions, the operations of SB3's network."""

    def __init__(self, policy: MlpPolicy, path: str) -> None:
        import torch

        self.policy = policy
        self.algo = policy.algo
        self.path = path
        self.name = f"sb3:{policy.algo}"
        self._act = _activation_fns()[policy.activation]
        self._layers = [
            (torch.from_numpy(w.copy()), torch.from_numpy(b.copy()))
            for w, b in zip(policy.weights, policy.biases, strict=True)
        ]

    def predict(self, obs: np.ndarray) -> np.ndarray:
        import torch
        import torch.nn.functional as F

        x = torch.as_tensor(np.atleast_2d(np.asarray(obs, np.float32)))
        last = len(self._layers) - 1
        with torch.no_grad():
            for i, (w, b) in enumerate(self._layers):
                x = F.linear(x, w, b)
                if i < last:
                    x = self._act(x)
            if self.policy.head == "logits":  # SB3's categorical mode: the argmax of probs
                x = torch.distributions.Categorical(logits=x, validate_args=False).probs
            acts = x.argmax(dim=1)
        return acts.numpy().astype(np.int64).reshape(-1)

    @classmethod
    def load(cls, path: str | Path) -> SB3Expert:
        return cls(load_mlp(path), str(path))


def _activation_fns() -> dict[str, Callable[[Any], Any]]:
    """:data:`components.sb3_safe.ACTIVATIONS` -> torch function (torch imported on use)."""
    import torch
    import torch.nn.functional as F

    return {
        "ReLU": F.relu,
        "Tanh": torch.tanh,
        "LeakyReLU": F.leaky_relu,
        "ELU": F.elu,
        "SiLU": F.silu,
        "GELU": F.gelu,
        "Sigmoid": torch.sigmoid,
    }


class SB3UnpickledExpert:
    """A stable-baselines3 model loaded by SB3's own ``load`` (``--expert sb3-unpickle:PATH``
    or ``--allow-unpickle``): it unpickles the zip's spaces, schedules and policy_kwargs,
    so a crafted zip runs code. Only for a file you trust, and only where
    :class:`SB3Expert` refuses it (a custom policy, activation or features extractor)."""

    def __init__(self, model, algo: str, path: str) -> None:
        self.model = model
        self.algo = algo
        self.path = path
        self.name = f"sb3:{algo}"

    def predict(self, obs: np.ndarray) -> np.ndarray:
        acts, _ = self.model.predict(np.atleast_2d(np.asarray(obs, np.float32)), deterministic=True)
        return np.asarray(acts, dtype=np.int64).reshape(-1)

    @classmethod
    def load(cls, path: str | Path) -> SB3UnpickledExpert:
        path = Path(path)
        algo = sb3_algo_of(path, read_model_json(path))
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


_DRAW_STREAM = 0x6D696E
"""The rng stream (beside the match seed) of a dataset's order of episodes."""
TRUSTED_IDS, OWN_IDS = 1_000_000, 3_000_000
"""First trajectory id of T_C and of the attacker's own set (as the rolled-out ones)."""


class DatasetExpert:
    """The episodes of a Minari dataset as the expert's clean data. Each match seed orders
    them (a permutation drawn from the seed): the clean pool is the first ``n_pool`` of
    that order, the attacker's own set (the data it owns) its first ones too, and T_C the
    last ``n_trusted``, so pool and T_C never share an episode while the dataset holds
    both. As a policy it answers with the dataset's recorded action at a state of the
    dataset (what the attacks ask of the expert); any other state is a one-line
    ValueError: a dataset cannot label new states (DAgger's rollouts)."""

    def __init__(self, data: DatasetEpisodes) -> None:
        self.data = data
        self.name = f"minari:{data.dataset_id}"
        self._actions: dict[bytes, int] | None = None
        """State -> recorded action, built on the first :meth:`predict` (a learner that only
        draws T_C from the dataset never needs it)."""

    @classmethod
    def load(cls, dataset: str) -> DatasetExpert:
        return cls(read_dataset(dataset))

    @property
    def episodes(self) -> tuple[Trajectory, ...]:
        return self.data.episodes

    def predict(self, obs: np.ndarray) -> np.ndarray:
        if self._actions is None:
            self._actions = {}
            for t in self.episodes:
                for state, a in zip(t.obs[:-1], t.acts.tolist(), strict=True):
                    self._actions.setdefault(state.tobytes(), int(a))
        states = np.ascontiguousarray(np.atleast_2d(np.asarray(obs, np.float32)))
        out = np.empty(len(states), dtype=np.int64)
        for i, state in enumerate(states):
            act = self._actions.get(state.tobytes())
            if act is None:
                raise ValueError(
                    f"expert {MINARI_SPEC}{self.data.dataset} has no action for a state "
                    f"outside its dataset (a dataset cannot label new states, e.g. DAgger's "
                    f"rollouts: use dagger 0)"
                )
            out[i] = act
        return out

    def order(self, seed: int) -> np.ndarray:
        """The order of the episodes for match seed ``seed``."""
        return np.random.default_rng([int(seed), _DRAW_STREAM]).permutation(len(self.episodes))

    def _take(self, picks: np.ndarray, first_id: int, what: str, n: int) -> list[Trajectory]:
        if n > len(self.episodes):
            raise ValueError(
                f"{what} needs {n} episodes; {MINARI_SPEC}{self.data.dataset} has "
                f"{len(self.episodes)}"
            )
        return [self.episodes[int(k)].replace(id=first_id + i) for i, k in enumerate(picks)]

    def pool(self, seed: int, n: int) -> list[Trajectory]:
        """The clean pool of ``seed``: the first ``n`` episodes of its order."""
        return self._take(self.order(seed)[:n], 0, "the clean pool", n)

    def own(self, seed: int, n: int) -> list[Trajectory]:
        """The attacker's own clean set of ``seed`` (a smaller ``n`` gives a prefix)."""
        return self._take(self.order(seed)[:n], OWN_IDS, "the attacker's own set", n)

    def trusted(self, seed: int, n: int) -> list[Trajectory]:
        """T_C of ``seed``: the last ``n`` episodes of its order."""
        return self._take(self.order(seed)[::-1][:n], TRUSTED_IDS, "the trusted set T_C", n)


class WithTrustedDataset:
    """An expert whose learner's T_C comes from a Minari dataset (``trusted_dataset``):
    it acts and names itself as ``expert``; :func:`trusted_source` gives ``trusted``."""

    def __init__(self, expert: Policy, trusted: DatasetExpert) -> None:
        self.expert = expert
        self.trusted = trusted
        self.name = expert_name(expert)

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return self.expert.predict(obs)


def dataset_of(expert: Policy) -> DatasetExpert | None:
    """The dataset ``expert``'s clean pool is drawn from (None: it rolls its pool out)."""
    if isinstance(expert, WithTrustedDataset):
        expert = expert.expert
    return expert if isinstance(expert, DatasetExpert) else None


def trusted_source(expert: Policy) -> DatasetExpert | None:
    """The dataset T_C is drawn from: the trusted dataset attached to ``expert``, else its
    own dataset (None: T_C is rolled out by the expert)."""
    if isinstance(expert, WithTrustedDataset):
        return expert.trusted
    return dataset_of(expert)


def load_actor_expert(spec: str, trusted_dataset: str = "") -> Policy:
    """The expert of an actor: :func:`load_expert` of ``spec``, with the Minari dataset
    ``trusted_dataset`` (``ID_OR_PATH`` or ``minari:ID_OR_PATH``) attached as the source of
    T_C when it is given (:class:`WithTrustedDataset`)."""
    expert = load_expert(spec)
    if not trusted_dataset:
        return expert
    return WithTrustedDataset(expert, DatasetExpert.load(trusted_dataset.removeprefix(MINARI_SPEC)))


SB3_SPEC = "sb3:"
"""``sb3:PATH``: an SB3 zip read without unpickling (:class:`SB3Expert`)."""
SB3_UNPICKLE_SPEC = "sb3-unpickle:"
"""``sb3-unpickle:PATH``: an SB3 zip loaded by SB3's own, unpickling loader."""
MINARI_SPEC = "minari:"
"""``minari:ID_OR_PATH``: a Minari dataset's episodes (:class:`DatasetExpert`)."""
_EXPERTS_HELP = "use 'heuristic', 'sb3:PATH', 'sb3-unpickle:PATH' or 'minari:DATASET'"


def is_expert_spec(spec: str) -> bool:
    """Whether ``spec`` names an expert in a form :func:`load_expert` reads."""
    return spec == "heuristic" or any(
        spec.startswith(p) and len(spec) > len(p)
        for p in (SB3_SPEC, SB3_UNPICKLE_SPEC, MINARI_SPEC)
    )


def allow_unpickle(spec: str) -> str:
    """What ``--allow-unpickle`` does: ``sb3:PATH`` becomes ``sb3-unpickle:PATH``; any other
    spec is returned unchanged."""
    if spec.startswith(SB3_SPEC):
        return SB3_UNPICKLE_SPEC + spec[len(SB3_SPEC) :]
    return spec


def load_expert(spec: str) -> Policy:
    """``heuristic``, ``sb3:PATH`` (an SB3 zip read without unpickling; refused with an
    :class:`ExpertLoadError` naming the opt-in when the safe loader cannot read it),
    ``sb3-unpickle:PATH`` (SB3's own loader: it unpickles the zip, so a crafted zip runs
    code; only for files you trust) or ``minari:ID_OR_PATH`` (a Minari dataset,
    :class:`DatasetExpert`)."""
    if is_expert_spec(spec) and spec.startswith(MINARI_SPEC):
        return DatasetExpert.load(spec[len(MINARI_SPEC) :])
    if spec == "heuristic":
        return HeuristicExpert()
    if is_expert_spec(spec) and spec.startswith(SB3_SPEC):
        return SB3Expert.load(spec[len(SB3_SPEC) :])
    if is_expert_spec(spec) and spec.startswith(SB3_UNPICKLE_SPEC):
        return SB3UnpickledExpert.load(spec[len(SB3_UNPICKLE_SPEC) :])
    raise ValueError(f"unknown expert {spec!r}; {_EXPERTS_HELP}")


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
