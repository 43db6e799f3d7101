"""Weighted behaviour cloning of :class:`~components.policies.MLPPolicy` networks, with torch:
one network (:func:`train_bc`), several as one stacked model (:func:`train_bc_many`,
:func:`train_bc_stacked`).

Every fit runs through one stacked trainer whose gradients are written out by hand (the
forward pass of a tanh MLP and the derivative of its weighted cross-entropy, batched matrix
products into buffers allocated once) rather than recorded by autograd: for networks of a
few thousand parameters the bookkeeping of autograd, torch's slow CPU ``tanh`` and matrix
products with four output columns cost more than the arithmetic. The result is the autograd
fit up to floating-point rounding (``tests/components/test_training.py`` compares them)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from components.optim import FlatAdam
from components.policies import MLPPolicy
from components.types import N_ACTIONS, OBS_DIM

__all__ = ["PartData", "from_torch", "to_torch", "train_bc", "train_bc_many", "train_bc_stacked"]


@dataclasses.dataclass
class PartData:
    """One partition's training data as the learner gathers it: per trajectory piece its
    states, actions and per-step weights."""

    obs: list[np.ndarray]
    acts: list[np.ndarray]
    w: list[np.ndarray]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (np.concatenate(self.obs), np.concatenate(self.acts), np.concatenate(self.w))

    def copy(self) -> PartData:
        """A copy whose lists can grow apart (the arrays are shared, never written)."""
        return PartData(list(self.obs), list(self.acts), list(self.w))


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
    (policy,) = train_bc_many(
        [(obs, acts, w)],
        [init],
        seeds=[seed],
        hidden=hidden,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        names=[name],
        min_updates=min_updates,
        n_classes=n_classes,
    )
    return policy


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
    n_classes: int = N_ACTIONS,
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
        net = to_torch(init) if init is not None else _new_net(hidden, gen, n_classes)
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


def _tanh_(z: torch.Tensor) -> torch.Tensor:
    """tanh in place, as 2 sigmoid(2 z) - 1 (the same function; torch's vectorised sigmoid
    is several times faster on the CPU than its tanh)."""
    return torch.sigmoid(z.mul_(2.0), out=z).mul_(2.0).sub_(1.0)


@dataclasses.dataclass
class _Params:
    """The parameters of every layer, stacked over the K policies, as views of one flat
    buffer (Adam's), their gradients views of another of the same layout, so that Adam
    updates all at once. The output layer is kept transposed ([K, out, in]) and computes
    the logits transposed ([K, out, batch]): a product with a handful of output columns is
    several times faster that way round."""

    adam: FlatAdam
    grad: torch.Tensor
    dims: list[tuple[int, int, int]]
    weights: list[torch.Tensor]
    biases: list[torch.Tensor]
    d_weights: list[torch.Tensor]
    d_biases: list[torch.Tensor]

    @property
    def last(self) -> int:
        """The index of the output layer."""
        return len(self.dims) - 1

    def read(self, j: int, name: str) -> MLPPolicy:
        """Policy ``j`` as its parameters stand now (copied out)."""
        last = self.last
        layers = [
            (self.weights[i][j].numpy().copy(), self.biases[i][j, 0].numpy().copy())
            if i < last
            else (self.weights[i][j].T.numpy().copy(), self.biases[i][j, :, 0].numpy().copy())
            for i in range(len(self.dims))
        ]
        return MLPPolicy(layers, name=name)


def _stack_params(inits: Sequence[MLPPolicy], lr: float) -> _Params:
    """The stacked parameters of ``inits`` (of the same layer shapes), copied in."""
    k = len(inits)
    shape = [w.shape for w, _ in inits[0].layers]
    n_layers = len(shape)
    last = n_layers - 1
    dims = [(k, *shape[i]) if i < last else (k, *shape[i][::-1]) for i in range(n_layers)]
    numels = [math.prod(d) + k * (d[2] if i < last else d[1]) for i, d in enumerate(dims)]
    adam = FlatAdam([torch.empty(sum(numels))], lr)  # torch.optim.Adam's update
    params = _Params(adam, torch.zeros_like(adam.flat), dims, [], [], [], [])
    offset = 0
    for i, d in enumerate(dims):
        n_w = math.prod(d)
        bias_shape = (k, 1, d[2]) if i < last else (k, d[1], 1)
        for buf, w_views, b_views in (
            (adam.flat, params.weights, params.biases),
            (params.grad, params.d_weights, params.d_biases),
        ):
            w_views.append(buf[offset : offset + n_w].view(d))
            b_views.append(buf[offset + n_w : offset + numels[i]].view(bias_shape))
        w_np = np.stack([p.layers[i][0] if i < last else p.layers[i][0].T for p in inits])
        params.weights[i].copy_(torch.from_numpy(w_np))
        params.biases[i].copy_(
            torch.from_numpy(np.stack([p.layers[i][1] for p in inits])).view(bias_shape)
        )
        offset += numels[i]
    return params


@dataclasses.dataclass(frozen=True)
class _Batches:
    """Every policy's minibatch rows for all the steps, into one concatenated data set whose
    extra last row (weight 0) pads the short batches: ``index[t]`` holds step ``t``'s rows,
    policy after policy, ``bsz`` each."""

    x: torch.Tensor
    y: torch.Tensor
    w: torch.Tensor
    index: torch.Tensor
    bsz: int


def _positive(
    data: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
) -> tuple[list[torch.Tensor], list[torch.Tensor], list[torch.Tensor]]:
    """Each data set's samples of positive weight, as tensors (states, actions, weights)."""
    xs, ys, ws = [], [], []
    for obs, acts, w in data:
        keep = np.asarray(w, np.float32) > 0
        xs.append(torch.from_numpy(np.asarray(obs, np.float32)[keep]))
        ys.append(torch.from_numpy(np.asarray(acts, np.int64)[keep]))
        ws.append(torch.from_numpy(np.asarray(w, np.float32)[keep]))
    if any(len(y) == 0 for y in ys):
        raise ValueError("every stacked policy needs at least one sample of positive weight")
    return xs, ys, ws


def _batches(
    data: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    gens: Sequence[torch.Generator],
    steps: int,
    batch_size: int,
) -> _Batches:
    """The minibatches of ``steps`` steps, policy k's drawn as seeded epoch permutations
    from ``gens[k]`` (the last batch of an epoch smaller)."""
    xs, ys, ws = _positive(data)
    k = len(ys)
    bsz = min(batch_size, max(len(y) for y in ys))
    index = np.full((max(steps, 0), k, bsz), sum(len(y) for y in ys), np.int64)
    offset = 0
    for j in range(k):
        gen, n = gens[j], len(ys[j])
        batches: list[np.ndarray] = []
        while len(batches) < steps:
            perm = torch.randperm(n, generator=gen).numpy()
            batches += [perm[lo : lo + batch_size] for lo in range(0, n, batch_size)]
        for t, b in enumerate(batches[:steps]):
            index[t, j, : len(b)] = b + offset
        offset += n
    return _Batches(
        torch.cat([*xs, torch.zeros((1, OBS_DIM))]),
        torch.cat([*ys, torch.zeros(1, dtype=torch.int64)]),
        torch.cat([*ws, torch.zeros(1)]),
        torch.from_numpy(index.reshape(max(steps, 0), k * bsz)),
        bsz,
    )


class _Buffers:
    """The activations (tanh outputs), their gradients and the logits of one step, allocated
    once (each step overwrites them)."""

    def __init__(self, dims: Sequence[tuple[int, int, int]], bsz: int) -> None:
        k, last = dims[0][0], len(dims) - 1
        self.hidden_acts = [torch.empty(k, bsz, d[2]) for d in dims[:last]]
        self.hidden_grads = [torch.empty(k, bsz, d[2]) for d in dims[:last]]
        self.slope = [torch.empty(k, bsz, d[2]) for d in dims[:last]]
        self.logits = torch.empty(k, dims[last][1], bsz)  # transposed: [K, classes, batch]
        self.minus_one = torch.full((k, 1, bsz), -1.0)


def _forward(p: _Params, buf: _Buffers, xb: torch.Tensor) -> torch.Tensor:
    """The logits of the batch ``xb`` ([K, batch, OBS_DIM]) into ``buf.logits``; returns the
    last hidden layer's activations."""
    h = xb
    for i in range(p.last):  # forward through the tanh layers
        torch.bmm(h, p.weights[i], out=buf.hidden_acts[i]).add_(p.biases[i])
        h = _tanh_(buf.hidden_acts[i])
    torch.bmm(p.weights[p.last], h.transpose(1, 2), out=buf.logits).add_(p.biases[p.last])
    return h


def _loss_grad(buf: _Buffers, yb: torch.Tensor, wb: torch.Tensor) -> torch.Tensor:
    """d loss / d logits of sum_k (sum_i w_ki CE_ki / sum_i w_ki), in place of the logits:
    policy k's (softmax - one-hot) times w_ki / sum_i w_ki (0 for the padding rows)."""
    g = buf.logits
    g.sub_(g.amax(dim=1, keepdim=True)).exp_()
    g.div_(g.sum(dim=1, keepdim=True))
    g.scatter_add_(1, yb, buf.minus_one)
    total = wb.sum(dim=2, keepdim=True)
    g.mul_(wb / torch.where(total > 0, total, 1.0))
    return g


def _backward(
    p: _Params, buf: _Buffers, g: torch.Tensor, h: torch.Tensor, xb: torch.Tensor
) -> None:
    """The gradients into ``p.grad``: the output layer (transposed), then the tanh layers."""
    last = p.last
    torch.bmm(g, h, out=p.d_weights[last])
    torch.sum(g, dim=2, keepdim=True, out=p.d_biases[last])
    if last:
        torch.bmm(g.transpose(1, 2), p.weights[last], out=buf.hidden_grads[last - 1])
    for i in range(last - 1, -1, -1):
        gi = buf.hidden_grads[i]
        a = buf.hidden_acts[i]
        gi.mul_(torch.mul(a, a, out=buf.slope[i]).neg_().add_(1.0))  # tanh' = 1 - tanh^2
        below = buf.hidden_acts[i - 1] if i else xb
        torch.bmm(below.transpose(1, 2), gi, out=p.d_weights[i])
        torch.sum(gi, dim=1, keepdim=True, out=p.d_biases[i])
        if i:
            torch.bmm(gi, p.weights[i].transpose(1, 2), out=buf.hidden_grads[i - 1])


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
    steps = max((int(u) for u in updates), default=0)
    batches = _batches(data, gens, steps, batch_size)
    params = _stack_params(inits, lr)
    buf = _Buffers(params.dims, batches.bsz)
    bsz = batches.bsz
    out: list[MLPPolicy | None] = [None] * k
    for j in range(k):
        if int(updates[j]) <= 0:
            out[j] = params.read(j, names[j])
    with torch.no_grad():
        for t in range(steps):
            idx = batches.index[t]
            xb = torch.index_select(batches.x, 0, idx).view(k, bsz, OBS_DIM)
            yb = torch.index_select(batches.y, 0, idx).view(k, 1, bsz)
            wb = torch.index_select(batches.w, 0, idx).view(k, 1, bsz)
            h = _forward(params, buf, xb)
            _backward(params, buf, _loss_grad(buf, yb, wb), h, xb)
            params.adam.step(params.grad)
            for j in range(k):
                if int(updates[j]) == t + 1:
                    out[j] = params.read(j, names[j])
    return [p if p is not None else params.read(j, names[j]) for j, p in enumerate(out)]
