"""Where in a trajectory is the reward most sensitive to the state? (the adversary's Delta)

Algorithm 2 ranks the states of a trajectory by the gradient of the reward with respect to
the state. LunarLander's own reward is ``shaping(s') - shaping(s)`` minus fuel, with

    shaping = -100 |(x, y)| - 100 |(vx, vy)| - 100 |angle| + 10 leg1 + 10 leg2,

whose gradient norm is sqrt(3) * 100 ~ 173.2 at every state with non-zero position and
velocity (:func:`shaping_grad_norm`): ranking by it is meaningless. We therefore offer:

- :class:`RewardModel` (default): a small MLP r(s, a) fitted by least squares on clean
  transitions (s_t, a_t, r_t); Delta_t = |d r(s_t, a_t) / d s_t| by torch autograd. The
  fitted model must explain the large terminal and contact rewards, so its gradient peaks
  around touchdown and crashes — the states that decide the outcome.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from components.optim import FlatAdam
from components.types import N_ACTIONS, OBS_DIM, Trajectory

__all__ = ["RewardModel", "shaping_grad_norm"]


def shaping_grad_norm(obs: np.ndarray) -> np.ndarray:
    """Norm of the gradient of LunarLander's shaping potential at each state (analytic)."""
    s = torch.as_tensor(np.atleast_2d(obs), dtype=torch.float64).clone().requires_grad_(True)
    shaping = (
        -100 * torch.sqrt(s[:, 0] ** 2 + s[:, 1] ** 2)
        - 100 * torch.sqrt(s[:, 2] ** 2 + s[:, 3] ** 2)
        - 100 * torch.abs(s[:, 4])
        + 10 * s[:, 6]
        + 10 * s[:, 7]
    )
    (g,) = torch.autograd.grad(shaping.sum(), s)
    return g[:, :6].norm(dim=1).numpy()


class RewardModel:
    """MLP r(s, a) fitted on clean transitions; its state gradient ranks steps."""

    def __init__(self, net: nn.Module, mu: np.ndarray, sd: np.ndarray) -> None:
        self.net = net
        self.mu = torch.as_tensor(mu, dtype=torch.float32)
        self.sd = torch.as_tensor(sd, dtype=torch.float32)

    @classmethod
    def fit(
        cls,
        trajs: Sequence[Trajectory],
        *,
        seed: int,
        hidden: int = 64,
        epochs: int = 8,
        batch_size: int = 1024,
        lr: float = 3e-3,
        max_samples: int = 200_000,
    ) -> RewardModel:
        if not trajs:
            raise ValueError("the reward model needs at least one clean trajectory")
        obs = np.concatenate([t.obs[:-1] for t in trajs])
        acts = np.concatenate([t.acts for t in trajs])
        rews = np.concatenate([t.rews for t in trajs]).astype(np.float32)
        rng = np.random.default_rng(seed)
        if len(rews) > max_samples:
            keep = rng.choice(len(rews), max_samples, replace=False)
            obs, acts, rews = obs[keep], acts[keep], rews[keep]
        mu = obs.mean(axis=0)
        sd = obs.std(axis=0) + 1e-6
        gen = torch.Generator().manual_seed(int(seed))
        torch.manual_seed(int(seed))  # nn.Linear's default init; seeded, then not relied on
        net = nn.Sequential(
            nn.Linear(OBS_DIM + N_ACTIONS, hidden),
            nn.Tanh(),
            nn.Linear(hidden, hidden),
            nn.Tanh(),
            nn.Linear(hidden, 1),
        )
        model = cls(net, mu, sd)
        x = model._inputs(torch.from_numpy(obs), torch.from_numpy(acts))
        y = torch.from_numpy(rews)
        opt = FlatAdam.of_module(net, lr)  # torch.optim.Adam's update, one buffer
        for _ in range(epochs):
            perm = torch.randperm(len(y), generator=gen)
            for lo in range(0, len(y), batch_size):
                idx = perm[lo : lo + batch_size]
                loss = nn.functional.mse_loss(net(x[idx]).squeeze(1), y[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
        return model

    def _inputs(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        onehot = nn.functional.one_hot(acts.long(), N_ACTIONS).float()
        return torch.cat([(obs - self.mu) / self.sd, onehot], dim=1)

    def predict(self, obs: np.ndarray, acts: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = self._inputs(torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(acts))
            return self.net(x).squeeze(1).numpy()

    def grad_norms(self, traj: Trajectory) -> np.ndarray:
        """|d r(s_t, a_t) / d s_t| for every step t, shape (T,)."""
        s = torch.from_numpy(np.array(traj.obs[:-1])).requires_grad_(True)
        r = self.net(self._inputs(s, torch.from_numpy(np.array(traj.acts))))
        (g,) = torch.autograd.grad(r.sum(), s)
        return g.norm(dim=1).numpy().astype(np.float64)

    __call__ = grad_norms
