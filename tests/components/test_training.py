"""The behaviour-cloning trainer against an independent reference: torch's autograd through
``nn.Sequential`` (``nn.Tanh``, ``cross_entropy``) and ``torch.optim.Adam``, on the schedule
``train_bc`` documents (samples of weight 0 dropped, one seeded permutation per epoch cut into
batches, at least ``epochs`` epochs and ``min_updates`` steps)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch
from torch import nn

from components.policies import MLPPolicy
from components.training import to_torch, train_bc, train_bc_many, train_bc_stacked


def _reference(obs, acts, w, init: MLPPolicy, *, seed, steps, batch_size=512, lr=3e-3):
    """``steps`` Adam steps of weighted cross-entropy from ``init``, with autograd."""
    keep = w > 0
    x = torch.from_numpy(obs[keep].astype(np.float32))
    y = torch.from_numpy(acts[keep].astype(np.int64))
    ww = torch.from_numpy(w[keep].astype(np.float32))
    net = to_torch(init)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    done = 0
    while done < steps:
        perm = torch.randperm(len(y), generator=gen)
        for lo in range(0, len(y), batch_size):
            if done == steps:
                break
            idx = perm[lo : lo + batch_size]
            ce = nn.functional.cross_entropy(net(x[idx]), y[idx], reduction="none")
            loss = (ce * ww[idx]).sum() / ww[idx].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            done += 1
    return [
        (m.weight.detach().numpy().T, m.bias.detach().numpy())
        for m in net
        if isinstance(m, nn.Linear)
    ]


def _data(rng, n, n_classes=4, zero_frac=0.2):
    x = rng.normal(size=(n, 8)).astype(np.float32)
    y = ((x[:, 0] > 0) + 2 * (x[:, 1] > 0)).astype(np.int64) % n_classes
    w = rng.choice([0.25, 1.0], size=n).astype(np.float32)
    w[rng.random(n) < zero_frac] = 0.0
    return x, y, w


def _random_policy(rng, hidden, n_out):
    sizes = [8, *hidden, n_out]
    return MLPPolicy(
        [
            (
                rng.normal(scale=0.5, size=(a, b)).astype(np.float32),
                rng.normal(scale=0.1, size=b).astype(np.float32),
            )
            for a, b in itertools.pairwise(sizes)
        ]
    )


def _close(got: MLPPolicy, ref, atol):
    assert len(got.layers) == len(ref)
    for (w, b), (rw, rb) in zip(got.layers, ref, strict=True):
        np.testing.assert_allclose(w, rw, atol=atol)
        np.testing.assert_allclose(b, rb, atol=atol)


@pytest.mark.parametrize("hidden", [(64, 64), (16,), ()])
def test_stacked_fits_follow_autograd_and_adam(hidden):
    """Three policies of different data sizes (so different step counts: each is read out
    after its own last step) trained together equal three autograd runs."""
    rng = np.random.default_rng(0)
    data = [_data(rng, n) for n in (1300, 300, 41)]
    inits = [_random_policy(rng, hidden, 4) for _ in data]
    kw = dict(epochs=3, min_updates=25, batch_size=256)
    got = train_bc_many(data, inits, seeds=[11, 12, 13], **kw)
    for j, ((x, y, w), init) in enumerate(zip(data, inits, strict=True)):
        n = int((w > 0).sum())
        per_epoch = math.ceil(n / 256)
        steps = max(3, math.ceil(25 / per_epoch)) * per_epoch
        ref = _reference(x, y, w, init, seed=11 + j, steps=steps, batch_size=256)
        _close(got[j], ref, atol=2e-5)
        assert not np.allclose(got[j].layers[0][0], init.layers[0][0])  # it did train


def test_single_fit_with_five_classes_follows_autograd():
    """``train_bc`` (one network, e.g. the selector's five outputs) from an init."""
    rng = np.random.default_rng(1)
    x, y, w = _data(rng, 2000, n_classes=5)
    init = _random_policy(rng, (64, 64), 5)
    got = train_bc(x, y, w, seed=4, init=init, epochs=2, min_updates=1, n_classes=5)
    n = int((w > 0).sum())
    ref = _reference(x, y, w, init, seed=4, steps=2 * math.ceil(n / 512))
    _close(got, ref, atol=2e-5)


def test_continued_fits_follow_autograd():
    """``train_bc_stacked``: a fixed number of steps for every policy."""
    rng = np.random.default_rng(2)
    data = [_data(rng, n) for n in (700, 90)]
    inits = [_random_policy(rng, (64, 64), 4) for _ in data]
    got = train_bc_stacked(data, inits, seeds=[5, 6], updates=40)
    for j, ((x, y, w), init) in enumerate(zip(data, inits, strict=True)):
        _close(got[j], _reference(x, y, w, init, seed=5 + j, steps=40), atol=2e-5)


def test_trained_policy_predicts_its_labels():
    """Not only equal to the reference: the fit learns a separable rule."""
    rng = np.random.default_rng(3)
    x, y, _ = _data(rng, 3000, zero_frac=0.0)
    pol = train_bc(x, y, seed=0, epochs=20)
    assert np.mean(pol.predict(x) == y) > 0.95
