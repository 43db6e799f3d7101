"""FlatAdam: torch.optim.Adam's update over one flat buffer, bit for bit."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from components.optim import FlatAdam


def _net(seed: int) -> nn.Sequential:
    torch.manual_seed(seed)
    return nn.Sequential(
        nn.Linear(8, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 5)
    )


def _train(net: nn.Module, opt, steps: int) -> list[torch.Tensor]:
    gen = torch.Generator().manual_seed(1)
    x = torch.randn(3000, 8, generator=gen)
    y = torch.randint(0, 5, (3000,), generator=gen)
    w = torch.rand(3000, generator=gen)
    for _ in range(steps):
        idx = torch.randint(0, 3000, (257,), generator=gen)
        loss_each = nn.functional.cross_entropy(net(x[idx]), y[idx], reduction="none")
        loss = (loss_each * w[idx]).sum() / w[idx].sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return [p.detach().clone() for p in net.parameters()]


@pytest.mark.parametrize("lr", [3e-3, 1e-2])
def test_flat_adam_follows_torch_adam_bit_for_bit(lr):
    """Same network, same batches: every parameter equal after 300 steps (any other order
    of the operations, or a missed bias correction, shows up as a rounding difference)."""
    ref = [p.detach().clone() for p in _net(0).parameters()]  # the start
    a_net, b_net = _net(0), _net(0)
    a = _train(a_net, torch.optim.Adam(a_net.parameters(), lr=lr), 300)
    b = _train(b_net, FlatAdam.of_module(b_net, lr), 300)
    assert [t.shape for t in a] == [t.shape for t in ref]
    for u, v in zip(a, b, strict=True):
        assert torch.equal(u, v)
    # and it did train: the parameters moved
    assert not all(torch.equal(u, v) for u, v in zip(a, ref, strict=True))


def test_parameters_are_views_of_the_flat_buffer():
    net = _net(0)
    opt = FlatAdam.of_module(net, 1e-3)
    with torch.no_grad():
        opt.flat.zero_()
    assert all(float(p.detach().abs().sum()) == 0.0 for p in net.parameters())
    assert opt.flat.numel() == sum(p.numel() for p in net.parameters())


def test_leaf_tensors_train_like_torch_adam():
    """The stacked trainer's leaves (not module parameters)."""
    gen = torch.Generator().manual_seed(3)
    init = torch.randn(4, 8, 3, generator=gen)
    x = torch.randn(4, 50, 8, generator=gen)
    out = []
    for make in (lambda ps: torch.optim.Adam(ps, lr=5e-3), lambda ps: FlatAdam(ps, 5e-3)):
        w = init.clone().requires_grad_(True)
        b = torch.zeros(4, 1, 3).requires_grad_(True)
        opt = make([w, b])
        for _ in range(50):
            loss = torch.tanh(torch.baddbmm(b, x, w)).square().sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
        out.append((w.detach().clone(), b.detach().clone()))
    assert torch.equal(out[0][0], out[1][0]) and torch.equal(out[0][1], out[1][1])


def test_no_parameters_is_an_error():
    with pytest.raises(ValueError, match="at least one parameter"):
        FlatAdam([], 1e-3)
