"""Adam over one flat parameter buffer.

A policy here is a few thousand parameters in six tensors, and ``torch.optim.Adam`` applies
its update tensor by tensor, through the optimizer's hooks and bookkeeping: for such a
network that per-step Python cost exceeds the arithmetic of the update itself. :class:`FlatAdam`
keeps every parameter in one contiguous buffer (the parameters are views of it) and applies
torch's own single-tensor Adam arithmetic to the whole buffer at once: the same elementwise
operations in the same order, so the trajectory of the parameters is the one
``torch.optim.Adam`` would give (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["FlatAdam"]


class FlatAdam:
    """Adam (``torch.optim.Adam`` defaults: betas (0.9, 0.999), eps 1e-8, no weight decay,
    no amsgrad) over ``params``, which it moves into one flat buffer.

    Build it with the leaf tensors (or ``nn.Parameter`` of modules, which are rebound in
    place) *before* the first forward pass; afterwards every parameter is a view of
    :attr:`flat`.
    """

    def __init__(
        self,
        params: Sequence[torch.Tensor],
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        params = list(params)
        if not params:
            raise ValueError("FlatAdam needs at least one parameter")
        with torch.no_grad():
            self.flat = torch.cat([p.detach().reshape(-1) for p in params]).contiguous()
        self.params = []
        offset = 0
        for p in params:
            view = self.flat[offset : offset + p.numel()].view(p.shape)
            offset += p.numel()
            with torch.no_grad():
                p.data = view  # p now shares the flat buffer's storage
            self.params.append(p)
        self.lr, (self.beta1, self.beta2), self.eps = float(lr), betas, float(eps)
        self.exp_avg = torch.zeros_like(self.flat)
        self.exp_avg_sq = torch.zeros_like(self.flat)
        self.steps = 0

    @classmethod
    def of_module(cls, module: nn.Module, lr: float) -> FlatAdam:
        return cls(list(module.parameters()), lr)

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self, grad: torch.Tensor | None = None) -> None:
        """One update, from the parameters' ``.grad`` or from ``grad``, a gradient laid out
        like :attr:`flat` (a caller that computes its gradients itself)."""
        if grad is None:
            grad = torch.cat([p.grad.reshape(-1) for p in self.params])  # type: ignore[union-attr]
        self.steps += 1
        # torch.optim.adam._single_tensor_adam (capturable and differentiable off)
        self.exp_avg.lerp_(grad, 1 - self.beta1)
        self.exp_avg_sq.mul_(self.beta2).addcmul_(grad, grad, value=1 - self.beta2)
        step = float(self.steps)
        bias_correction1 = 1 - self.beta1**step
        bias_correction2 = 1 - self.beta2**step
        step_size = self.lr / bias_correction1
        denom = (self.exp_avg_sq.sqrt() / bias_correction2**0.5).add_(self.eps)
        self.flat.addcdiv_(self.exp_avg, denom, value=-step_size)
