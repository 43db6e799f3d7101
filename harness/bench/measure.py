"""Measuring helpers of ``lfd-arena bench``: machine info, load average, best-of timing,
JSON-safe results."""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numba.core.config as numba_config
import numpy as np

from harness.reporting.provenance import cpu_model

__all__ = ["best_of", "cpu_model", "json_safe", "loadavg_1min", "machine_info"]


def loadavg_1min() -> float:
    return round(os.getloadavg()[0], 2)


def numba_threads() -> int:
    """numba's ``NUMBA_NUM_THREADS``: the most threads its parallel kernels may use."""
    # numba's config module sets its attributes from the environment at import
    return int(numba_config.NUMBA_NUM_THREADS)  # pyright: ignore[reportAttributeAccessIssue]


def machine_info() -> dict[str, Any]:
    return {
        "cpu_count": os.cpu_count(),
        "cpu_model": cpu_model(),
        "numba_threads": numba_threads(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def best_of(fn: Callable[[], Any], repeat: int) -> tuple[float, float, Any]:
    """Best wall time over ``repeat`` calls, that call's process CPU time, the last result."""
    best_w, best_c, out = math.inf, math.inf, None
    for _ in range(max(1, repeat)):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        if w < best_w:
            best_w, best_c = w, c
    return best_w, best_c, out


def json_safe(obj: Any) -> Any:
    """JSON-safe copy: numpy scalars and arrays to Python, NaN and inf to None."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj
