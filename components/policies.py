"""Learned policies: a small MLP trained by weighted behaviour cloning.

The network is trained with torch; acting uses a numpy forward pass on the weights, which
is several times faster than torch for the tiny batches of an evaluation loop and lets a
policy travel between processes as a handful of numpy arrays (``weights()``), never as a
pickled Python object.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from components.types import N_ACTIONS, OBS_DIM, Trajectory

__all__ = ["MLPPolicy", "stack_transitions", "train_bc"]


class MLPPolicy:
    """Greedy policy of an MLP ``obs -> logits`` with tanh hidden layers."""

    def __init__(self, layers: Sequence[tuple[np.ndarray, np.ndarray]], name: str = "bc") -> None:
        self.layers = [(np.asarray(w, np.float32), np.asarray(b, np.float32)) for w, b in layers]
        if self.layers[0][0].shape[0] != OBS_DIM:
            raise ValueError(
                f"policy weights must take {OBS_DIM} inputs, got {self.layers[0][0].shape[0]}"
            )
        for (w1, _), (w2, b2) in zip(self.layers, self.layers[1:], strict=False):
            if w1.shape[1] != w2.shape[0] or b2.shape != (w2.shape[1],):
                raise ValueError("policy weight shapes do not chain")
        self.name = name

    def logits(self, obs: np.ndarray) -> np.ndarray:
        h = np.atleast_2d(np.asarray(obs, np.float32))
        for w, b in self.layers[:-1]:
            h = np.tanh(h @ w + b)
        w, b = self.layers[-1]
        return h @ w + b

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return np.argmax(self.logits(obs), axis=1).astype(np.int64)

    def weights(self) -> list[np.ndarray]:
        """Flat list [W0, b0, W1, b1, ...] of float32 arrays."""
        return [a for wb in self.layers for a in wb]

    @classmethod
    def from_weights(cls, arrays: Sequence[np.ndarray], name: str = "bc") -> MLPPolicy:
        if len(arrays) % 2:
            raise ValueError(f"expected pairs of (weight, bias) arrays, got {len(arrays)} arrays")
        return cls([(arrays[i], arrays[i + 1]) for i in range(0, len(arrays), 2)], name=name)

    def to_torch(self) -> nn.Sequential:
        mods: list[nn.Module] = []
        for k, (w, b) in enumerate(self.layers):
            lin = nn.Linear(w.shape[0], w.shape[1])
            with torch.no_grad():
                lin.weight.copy_(torch.from_numpy(w.T.copy()))
                lin.bias.copy_(torch.from_numpy(b.copy()))
            mods.append(lin)
            if k < len(self.layers) - 1:
                mods.append(nn.Tanh())
        return nn.Sequential(*mods)

    @classmethod
    def from_torch(cls, net: nn.Sequential, name: str = "bc") -> MLPPolicy:
        lins = [m for m in net if isinstance(m, nn.Linear)]
        return cls(
            [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()) for m in lins],
            name=name,
        )


def _new_net(hidden: Sequence[int], gen: torch.Generator, n_out: int = N_ACTIONS) -> nn.Sequential:
    sizes = [OBS_DIM, *hidden, n_out]
    mods: list[nn.Module] = []
    for k in range(len(sizes) - 1):
        lin = nn.Linear(sizes[k], sizes[k + 1])
        bound = 1.0 / np.sqrt(sizes[k])
        with torch.no_grad():
            lin.weight.uniform_(-bound, bound, generator=gen)
            lin.bias.uniform_(-bound, bound, generator=gen)
        mods.append(lin)
        if k < len(sizes) - 2:
            mods.append(nn.Tanh())
    return nn.Sequential(*mods)


def stack_transitions(
    trajs: Sequence[Trajectory], weights: Sequence[float] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(obs, acts, sample weights) of all steps of ``trajs`` (last observation dropped)."""
    if not trajs:
        return (np.zeros((0, OBS_DIM), np.float32), np.zeros(0, np.int64), np.zeros(0, np.float32))
    obs = np.concatenate([t.obs[:-1] for t in trajs])
    acts = np.concatenate([t.acts for t in trajs])
    w = np.ones(len(acts), np.float32) if weights is None else np.concatenate(
        [np.full(len(t), float(b), np.float32) for t, b in zip(trajs, weights, strict=True)]
    )
    return obs, acts, w


def train_bc(
    obs: np.ndarray,
    acts: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    seed: int,
    hidden: Sequence[int] = (64, 64),
    epochs: int = 30,
    batch_size: int = 512,
    lr: float = 3e-3,
    init: MLPPolicy | None = None,
    name: str = "bc",
    n_classes: int = N_ACTIONS,
    min_updates: int = 600,
) -> MLPPolicy:
    """Weighted behaviour cloning: minimise sum_i w_i * CE(pi(s_i), a_i) / sum_i w_i.

    ``init`` continues training from an existing policy (the DAgger update); otherwise the
    network is initialised from ``seed``. Small data sets get more epochs so that training
    makes at least ``min_updates`` gradient steps. Deterministic for a given seed and data.
    """
    obs = np.asarray(obs, np.float32)
    acts = np.asarray(acts, np.int64)
    w = np.ones(len(acts), np.float32) if weights is None else np.asarray(weights, np.float32)
    if not (len(obs) == len(acts) == len(w)):
        raise ValueError(f"obs, acts, weights lengths differ: {len(obs)}, {len(acts)}, {len(w)}")
    gen = torch.Generator().manual_seed(int(seed))
    net = init.to_torch() if init is not None else _new_net(hidden, gen, n_classes)
    keep = w > 0
    obs, acts, w = obs[keep], acts[keep], w[keep]
    if len(acts) == 0:
        return MLPPolicy.from_torch(net, name=name)
    x = torch.from_numpy(obs)
    y = torch.from_numpy(acts)
    ww = torch.from_numpy(w)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    n = len(y)
    per_epoch = math.ceil(n / batch_size)
    epochs = max(epochs, math.ceil(min_updates / per_epoch))
    for _ in range(epochs):
        perm = torch.randperm(n, generator=gen)
        for lo in range(0, n, batch_size):
            idx = perm[lo : lo + batch_size]
            loss_each = nn.functional.cross_entropy(net(x[idx]), y[idx], reduction="none")
            loss = (loss_each * ww[idx]).sum() / ww[idx].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return MLPPolicy.from_torch(net, name=name)
