"""Train a stable-baselines3 expert for LunarLander-v3 with the RL Zoo's hyperparameters."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import stable_baselines3 as sb3
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from tqdm import tqdm

from components.env import ENV_ID
from components.evaluation import evaluate
from components.experts import SB3Expert
from components.types import EvalStats
from recordings import atomic_path

__all__ = ["ZOO_HYPERPARAMS", "train_expert"]

ZOO_HYPERPARAMS = {
    # rl-baselines3-zoo, hyperparams/dqn.yml and ppo.yml, LunarLander entries.
    "dqn": dict(
        n_timesteps=100_000,
        kwargs=dict(
            learning_rate=6.3e-4,
            batch_size=128,
            buffer_size=50_000,
            learning_starts=0,
            gamma=0.99,
            target_update_interval=250,
            train_freq=4,
            gradient_steps=-1,
            exploration_fraction=0.12,
            exploration_final_eps=0.1,
            policy_kwargs=dict(net_arch=[256, 256]),
        ),
    ),
    "ppo": dict(
        n_timesteps=1_000_000,
        n_envs=16,
        kwargs=dict(
            n_steps=1024, batch_size=64, gae_lambda=0.98, gamma=0.999, n_epochs=4, ent_coef=0.01
        ),
    ),
}


def train_expert(
    *,
    algo: str,
    out: str,
    timesteps: int | None,
    seed: int,
    n_eval: int,
    overwrite: bool,
    progress: bool,
) -> tuple[Path, EvalStats]:
    if algo not in ZOO_HYPERPARAMS:
        raise ValueError(f"unknown algorithm {algo!r}; choose dqn or ppo")
    hp = ZOO_HYPERPARAMS[algo]
    steps = int(timesteps if timesteps is not None else hp["n_timesteps"])
    if steps < 1:
        raise ValueError(f"timesteps must be >= 1, got {steps}")
    if n_eval < 1:
        raise ValueError(f"n_eval must be >= 1, got {n_eval}")
    path = Path(out)
    if path.suffix != ".zip":
        raise ValueError(f"output must end in .zip, got {out!r}")
    if path.exists() and not overwrite:
        raise ValueError(f"{out!r} exists; pass --overwrite to replace it")
    path.parent.mkdir(parents=True, exist_ok=True)
    if not os.access(path.parent, os.W_OK):
        raise ValueError(f"cannot write to {str(path.parent)!r}")
    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))

    class _Bar(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.bar: tqdm[Any] | None = None

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=steps, desc=f"train {algo}", unit="step", disable=not progress)

        def _started(self) -> tqdm[Any]:
            if self.bar is None:  # SB3 calls _on_training_start before any step
                raise RuntimeError("the progress bar is used before training started")
            return self.bar

        def _on_step(self) -> bool:
            self._started().update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self._started().close()

    if algo == "ppo":
        env = make_vec_env(ENV_ID, n_envs=hp["n_envs"], seed=seed)
        model = sb3.PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **hp["kwargs"])
    else:
        env = gym.make(ENV_ID)
        model = sb3.DQN("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **hp["kwargs"])
    model.learn(total_timesteps=steps, callback=_Bar())
    with atomic_path(path, overwrite=overwrite, suffix=".zip") as tmp:
        model.save(tmp)
    stats = cast(EvalStats, evaluate(SB3Expert.load(path), n_eval))  # no episodes asked for
    return path, stats
