"""What every actor of a run does first in its worker process: one thread for its compute."""

from __future__ import annotations

import torch

from components import frechet

__all__ = ["one_thread"]


def one_thread() -> None:
    """One thread for torch and the Fréchet kernels: an actor has one CPU (or none)."""
    torch.set_num_threads(1)
    try:
        frechet.set_threads(1)
    except Exception:
        pass
