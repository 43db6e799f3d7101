"""What every actor of a run does first in its worker process: one thread for its compute."""

from __future__ import annotations

import os
import sys

__all__ = ["one_thread"]


def one_thread() -> None:
    """One thread for torch and the Fréchet kernels: an actor has one CPU (or none).

    Only what the process has loaded is set, so that an actor that never trains or scores
    (an evaluator) does not load torch or numba for it; torch loaded later starts with one
    thread too (it reads ``OMP_NUM_THREADS`` when it loads)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
    frechet = sys.modules.get("components.frechet")
    if frechet is not None:
        try:
            frechet.set_threads(1)
        except Exception:
            pass
