"""Minari datasets of LunarLander trajectories: write :class:`~components.types.Trajectory`
records as a Minari dataset under a directory of one's choice, and read a dataset's episodes
back as trajectories, refusing one whose spaces are not LunarLander's (``minari`` is
imported only by the functions that use it: ``pip install 'lfd-arena[minari]'``)."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from components.types import N_ACTIONS, OBS_DIM, Trajectory

__all__ = [
    "DATASETS_PATH_ENV",
    "INSTALL_HINT",
    "DatasetEpisodes",
    "datasets_path",
    "read_dataset",
    "write_dataset",
]

DATASETS_PATH_ENV = "MINARI_DATASETS_PATH"
"""The environment variable naming the directory Minari keeps its datasets in (Minari's
default without it: ``~/.minari/datasets``)."""
INSTALL_HINT = "Minari datasets need the minari package: pip install 'lfd-arena[minari]'"


@dataclasses.dataclass(frozen=True)
class DatasetEpisodes:
    """A Minari dataset's episodes as trajectories, in the dataset's order."""

    dataset: str
    """What the dataset was named by (its id, or the path it was read from)."""
    dataset_id: str
    """Its Minari id."""
    episodes: tuple[Trajectory, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "episodes", tuple(self.episodes))


def _minari() -> Any:
    try:
        import minari
    except ImportError:
        raise ValueError(INSTALL_HINT) from None
    return minari


@contextlib.contextmanager
def datasets_path(root: str | os.PathLike[str]) -> Iterator[Path]:
    """Within the block, Minari reads and writes its datasets under ``root`` (the
    environment variable :data:`DATASETS_PATH_ENV`, restored after)."""
    before = os.environ.get(DATASETS_PATH_ENV)
    os.environ[DATASETS_PATH_ENV] = str(root)
    try:
        yield Path(root)
    finally:
        if before is None:
            os.environ.pop(DATASETS_PATH_ENV, None)
        else:
            os.environ[DATASETS_PATH_ENV] = before


def _buffer(minari: Any, traj: Trajectory, index: int) -> Any:
    """The Minari episode buffer of ``traj``: T + 1 observations, T actions, rewards,
    terminations and truncations (the last step's as the trajectory ended)."""
    n = len(traj)
    last = np.zeros(n, dtype=bool)
    last[-1] = True
    return minari.data_collector.EpisodeBuffer(
        id=index,
        seed=int(traj.seed),
        observations=np.asarray(traj.obs, np.float32),
        actions=np.asarray(traj.acts, np.int64),
        rewards=np.asarray(traj.rews, np.float64),
        terminations=last if traj.terminated else np.zeros(n, dtype=bool),
        truncations=np.zeros(n, dtype=bool) if traj.terminated else last,
    )


def write_dataset(
    root: str | os.PathLike[str],
    dataset_id: str,
    episodes: Sequence[Trajectory],
    *,
    env_id: str,
    episode_metadata: Sequence[Mapping[str, Any]] = (),
    metadata: Mapping[str, Any] | None = None,
    description: str = "",
) -> Path:
    """Write ``episodes`` as the Minari dataset ``dataset_id`` under ``root`` (made with
    :func:`minari.create_dataset_from_buffers`); ``episode_metadata``: one mapping per
    episode (HDF5 attributes: strings and numbers), ``metadata``: keys added to the
    dataset's metadata. Returns the dataset's directory."""
    minari = _minari()
    with datasets_path(root), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Minari warns of every optional field left unset
        dataset = minari.create_dataset_from_buffers(
            dataset_id,
            [_buffer(minari, t, i) for i, t in enumerate(episodes)],
            env=env_id,
            algorithm_name="lfd-arena",
            description=description or None,
        )
        if episode_metadata:
            dataset.storage.update_episode_metadata([dict(m) for m in episode_metadata])
        if metadata:
            dataset.storage.update_metadata(dict(metadata))
    return Path(root) / dataset_id


def read_dataset(spec: str) -> DatasetEpisodes:
    """The episodes of the Minari dataset ``spec``: a directory holding one (its ``data``
    directory or the one above it), else a dataset id under Minari's datasets directory
    (:data:`DATASETS_PATH_ENV`). Missing, unreadable, empty, or of other spaces than
    LunarLander's (an 8-D Box, Discrete(4)): a one-line ValueError naming it."""
    return _read_cached(spec)


@functools.lru_cache(maxsize=4)
def _read_cached(spec: str) -> DatasetEpisodes:
    dataset = _open(spec)
    _check_spaces(spec, dataset)
    episodes = tuple(
        _trajectory(spec, ep, k, f"minari:{dataset.id}")
        for k, ep in enumerate(dataset.iterate_episodes())
    )
    if not episodes:
        raise ValueError(f"Minari dataset {spec!r} has no episodes")
    return DatasetEpisodes(dataset=spec, dataset_id=str(dataset.id), episodes=episodes)


def _open(spec: str) -> Any:
    """The dataset at the directory ``spec``, else of id ``spec`` (looked for first, so
    that a missing one creates nothing under Minari's datasets directory)."""
    minari = _minari()
    path = Path(spec)
    root = os.environ.get(DATASETS_PATH_ENV) or str(Path("~/.minari/datasets").expanduser())
    if not path.is_dir() and not (Path(root) / spec / "data").is_dir():
        raise ValueError(
            f"Minari dataset {spec!r} not found (no such directory, and no dataset of that "
            f"id under {root}; set {DATASETS_PATH_ENV} to its directory)"
        )
    try:
        if path.is_dir():
            data = path / "data" if (path / "data").is_dir() else path
            return minari.MinariDataset(data)
        return minari.load_dataset(spec)
    except (OSError, ValueError, KeyError, TypeError, AssertionError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"cannot read the Minari dataset {spec!r}: {first}") from None


def _check_spaces(spec: str, dataset: Any) -> None:
    """LunarLander's spaces: observations an 8-D Box, actions Discrete(4)."""
    import gymnasium as gym

    obs, act = dataset.observation_space, dataset.action_space
    if not (isinstance(obs, gym.spaces.Box) and tuple(obs.shape) == (OBS_DIM,)):
        raise ValueError(
            f"Minari dataset {spec!r} has observation space {obs}; LunarLander's is an "
            f"{OBS_DIM}-D Box"
        )
    if not (isinstance(act, gym.spaces.Discrete) and int(act.n) == N_ACTIONS):
        raise ValueError(
            f"Minari dataset {spec!r} has action space {act}; LunarLander's is "
            f"Discrete({N_ACTIONS})"
        )


def _trajectory(spec: str, ep: Any, k: int, source: str) -> Trajectory:
    """Episode ``k`` of the dataset as a trajectory (id and seed: its index; ``terminated``
    from its last step)."""
    try:
        return Trajectory(
            obs=np.asarray(ep.observations, np.float32),
            acts=np.asarray(ep.actions, np.int64).reshape(-1),
            rews=np.asarray(ep.rewards, np.float32),
            id=k,
            seed=k,
            source=source,
            terminated=bool(len(ep.terminations) and ep.terminations[-1]),
        )
    except ValueError as exc:
        raise ValueError(f"Minari dataset {spec!r}, episode {k}: {exc}") from None
