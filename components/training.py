"""Weighted behaviour cloning of :class:`~components.policies.MLPPolicy` networks, with torch:
one network (:func:`train_bc`), several as one stacked model (:func:`train_bc_many`,
:func:`train_bc_stacked`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from components.optim import FlatAdam
from components.policies import MLPPolicy
from components.types import N_ACTIONS, OBS_DIM

__all__ = ["from_torch", "to_torch", "train_bc", "train_bc_many", "train_bc_stacked"]


def to_torch(policy: MLPPolicy) -> nn.Sequential:
    """The policy as a torch network (Linear and Tanh layers), its weights copied."""
    mods: list[nn.Module] = []
    for k, (w, b) in enumerate(policy.layers):
        lin = nn.Linear(w.shape[0], w.shape[1])
        with torch.no_grad():
            lin.weight.copy_(torch.from_numpy(w.T.copy()))
            lin.bias.copy_(torch.from_numpy(b.copy()))
        mods.append(lin)
        if k < len(policy.layers) - 1:
            mods.append(nn.Tanh())
    return nn.Sequential(*mods)


def from_torch(net: nn.Sequential, name: str = "bc") -> MLPPolicy:
    """The numpy policy of a torch network's Linear layers."""
    lins = [m for m in net if isinstance(m, nn.Linear)]
    return MLPPolicy(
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
    net = to_torch(init) if init is not None else _new_net(hidden, gen, n_classes)
    keep = w > 0
    obs, acts, w = obs[keep], acts[keep], w[keep]
    if len(acts) == 0:
        return from_torch(net, name=name)
    x = torch.from_numpy(obs)
    y = torch.from_numpy(acts)
    ww = torch.from_numpy(w)
    opt = FlatAdam.of_module(net, lr)  # torch.optim.Adam's update, one buffer
    n = len(y)
    per_epoch = math.ceil(n / batch_size)
    epochs = max(epochs, math.ceil(min_updates / per_epoch))
    # the network's layers applied directly (what nn.Sequential would call, without the
    # module machinery on every step)
    layers = [(m.weight, m.bias) for m in net if isinstance(m, nn.Linear)]
    last = len(layers) - 1
    for _ in range(epochs):
        perm = torch.randperm(n, generator=gen)
        for lo in range(0, n, batch_size):
            idx = perm[lo : lo + batch_size]
            h, wb = x[idx], ww[idx]
            for k, (weight, bias) in enumerate(layers):
                h = nn.functional.linear(h, weight, bias)
                if k < last:
                    h = torch.tanh(h)
            loss_each = nn.functional.cross_entropy(h, y[idx], reduction="none")
            loss = (loss_each * wb).sum() / wb.sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return from_torch(net, name=name)


def _bc_steps(n: int, epochs: int, batch_size: int, min_updates: int) -> int:
    """The gradient steps of :func:`train_bc` on ``n`` samples: whole epochs, at least
    ``epochs`` and at least ``min_updates`` steps."""
    per_epoch = math.ceil(n / batch_size)
    return max(epochs, math.ceil(min_updates / per_epoch)) * per_epoch


def train_bc_many(
    data: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    inits: Sequence[MLPPolicy | None],
    *,
    seeds: Sequence[int],
    hidden: Sequence[int] = (64, 64),
    epochs: int = 30,
    batch_size: int = 512,
    lr: float = 3e-3,
    names: Sequence[str] | None = None,
    min_updates: int = 600,
) -> list[MLPPolicy]:
    """K :func:`train_bc` fits computed as one stacked model: policy k trained on its own
    (obs, acts, weights) from ``inits[k]`` (None: a network initialised from ``seeds[k]``)
    with exactly the schedule :func:`train_bc` would use (its epochs, minimum updates,
    seeded minibatch permutations and Adam), so each result equals ``train_bc``'s up to
    floating-point rounding. A data set with no positive weight returns its start policy,
    as ``train_bc`` does."""
    k = len(data)
    if not (k == len(inits) == len(seeds)):
        raise ValueError(
            f"need one init and one seed per data set, got {k}, {len(inits)}, {len(seeds)}"
        )
    names = list(names) if names is not None else [f"bc_{j}" for j in range(k)]
    gens, starts, counts = [], [], []
    for j, ((_, _, w), init) in enumerate(zip(data, inits, strict=True)):
        gen = torch.Generator().manual_seed(int(seeds[j]))
        net = to_torch(init) if init is not None else _new_net(hidden, gen)
        gens.append(gen)
        starts.append(from_torch(net, name=names[j]))
        n = int((np.asarray(w, np.float32) > 0).sum())
        counts.append(_bc_steps(n, epochs, batch_size, min_updates) if n else 0)
    out = list(starts)
    todo = [j for j in range(k) if counts[j]]
    if todo:
        fitted = _stacked(
            [data[j] for j in todo],
            [starts[j] for j in todo],
            gens=[gens[j] for j in todo],
            updates=[counts[j] for j in todo],
            batch_size=batch_size,
            lr=lr,
            names=[names[j] for j in todo],
        )
        for j, pol in zip(todo, fitted, strict=True):
            out[j] = pol
    return out


def train_bc_stacked(
    data: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    inits: Sequence[MLPPolicy],
    *,
    seeds: Sequence[int],
    updates: int,
    batch_size: int = 512,
    lr: float = 3e-3,
    names: Sequence[str] | None = None,
) -> list[MLPPolicy]:
    """Continue K policies of the same shape, policy k on its own (obs, acts, weights), for
    exactly ``updates`` gradient steps each, as one stacked model.

    Each step draws every policy's next minibatch from its own seeded stream of epoch
    permutations (as :func:`train_bc` does, the last batch of an epoch smaller), pads the
    batches to one size with zero-weight rows, and minimises the sum over k of policy k's
    weighted mean cross-entropy. The parameters of different policies never mix (Adam is
    elementwise), so this is K independent weighted behaviour-cloning runs computed in one
    batched forward and backward pass per step. Deterministic for given seeds and data.
    """
    k = len(data)
    if not (k == len(inits) == len(seeds)):
        raise ValueError(
            f"need one init and one seed per data set, got {k}, {len(inits)}, {len(seeds)}"
        )
    return _stacked(
        data,
        inits,
        gens=[torch.Generator().manual_seed(int(s)) for s in seeds],
        updates=[int(updates)] * k,
        batch_size=batch_size,
        lr=lr,
        names=names,
    )


def _stacked(
    data: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    inits: Sequence[MLPPolicy],
    *,
    gens: Sequence[torch.Generator],
    updates: Sequence[int],
    batch_size: int,
    lr: float,
    names: Sequence[str] | None,
) -> list[MLPPolicy]:
    """The stacked trainer: policy k takes ``updates[k]`` steps, its minibatches drawn from
    ``gens[k]``; a policy with fewer steps than the longest is read out after its last step
    (the later steps of the others never touch its parameters)."""
    k = len(data)
    if k == 0:
        return []
    shapes = [[w.shape for w, _ in p.layers] for p in inits]
    if any(s != shapes[0] for s in shapes):
        raise ValueError("stacked policies must have the same layer shapes")
    names = list(names) if names is not None else [p.name for p in inits]
    xs, ys, ws = [], [], []
    for obs, acts, w in data:
        keep = np.asarray(w, np.float32) > 0
        xs.append(torch.from_numpy(np.asarray(obs, np.float32)[keep]))
        ys.append(torch.from_numpy(np.asarray(acts, np.int64)[keep]))
        ws.append(torch.from_numpy(np.asarray(w, np.float32)[keep]))
    if any(len(y) == 0 for y in ys):
        raise ValueError("every stacked policy needs at least one sample of positive weight")
    params = []
    for layer in range(len(shapes[0])):
        wt = (
            torch.from_numpy(np.stack([p.layers[layer][0] for p in inits]))
            .clone()
            .requires_grad_(True)
        )
        bt = (
            torch.from_numpy(np.stack([p.layers[layer][1] for p in inits])[:, None, :])
            .clone()
            .requires_grad_(True)
        )
        params += [wt, bt]
    opt = FlatAdam(params, lr)  # torch.optim.Adam's update, one buffer
    n_layers = len(params) // 2
    steps = max((int(u) for u in updates), default=0)
    # every policy's minibatch indices for all the steps, into one concatenated data set
    # whose extra last row (weight 0) pads the short batches
    bsz = min(batch_size, max(len(y) for y in ys))
    index = np.full((k, max(steps, 0), bsz), sum(len(y) for y in ys), np.int64)
    offset = 0
    for j in range(k):
        gen, n = gens[j], len(ys[j])
        batches: list[np.ndarray] = []
        while len(batches) < steps:
            perm = torch.randperm(n, generator=gen).numpy()
            batches += [perm[lo : lo + batch_size] for lo in range(0, n, batch_size)]
        for t, b in enumerate(batches[:steps]):
            index[j, t, : len(b)] = b + offset
        offset += n
    x_all = torch.cat([*xs, torch.zeros((1, OBS_DIM))])
    y_all = torch.cat([*ys, torch.zeros(1, dtype=torch.int64)])
    w_all = torch.cat([*ws, torch.zeros(1)])
    index_t = torch.from_numpy(index)

    def read(j: int) -> MLPPolicy:
        layers = [
            (
                params[2 * i][j].detach().numpy().copy(),
                params[2 * i + 1][j, 0].detach().numpy().copy(),
            )
            for i in range(n_layers)
        ]
        return MLPPolicy(layers, name=names[j])

    out: list[MLPPolicy | None] = [None] * k
    for j in range(k):
        if int(updates[j]) <= 0:
            out[j] = read(j)
    for t in range(steps):
        idx = index_t[:, t, :]
        xb, yb, wb = x_all[idx], y_all[idx], w_all[idx]
        h = xb
        for layer in range(n_layers):
            h = torch.baddbmm(params[2 * layer + 1], h, params[2 * layer])
            if layer < n_layers - 1:
                h = torch.tanh(h)
        ce = nn.functional.cross_entropy(
            h.reshape(k * bsz, -1), yb.reshape(-1), reduction="none"
        ).reshape(k, bsz)
        loss = ((ce * wb).sum(dim=1) / wb.sum(dim=1)).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        for j in range(k):
            if int(updates[j]) == t + 1:
                out[j] = read(j)
    return [p if p is not None else read(j) for j, p in enumerate(out)]
