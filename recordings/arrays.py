"""Float32 arrays stored so that zstd finds their structure (format version 2).

An array of states or positions changes little from one step to the next, but its raw
float32 bytes look random to a compressor. ``pack_columns`` stores a (rows, cols) float32
array column by column: each value's 32-bit pattern as its difference (modulo 2**32) from
the value one row before (the first row from 0), and each column's differences split into
four byte planes, least significant byte first. The small, slowly varying differences
put long runs of equal high bytes side by side. It is exact: bit patterns, not float
values, are differenced, so NaN payloads, infinities and -0.0 come back unchanged.

A reader without this module undoes it in three numpy lines (``recordings/README.md``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["pack_columns", "unpack_columns"]


def pack_columns(arr: np.ndarray) -> bytes:
    """``arr`` (float32, 1-D or 2-D) as column-wise delta-coded byte planes."""
    a = np.ascontiguousarray(arr, dtype="<f4")
    a2 = a.reshape(-1, 1) if a.ndim == 1 else a
    bits = a2.view("<u4")
    diff = np.diff(bits, axis=0, prepend=np.zeros((1, a2.shape[1]), "<u4"))  # wraps mod 2**32
    planes = np.ascontiguousarray(diff.T).view(np.uint8).reshape(a2.shape[1], len(a2), 4)
    return np.ascontiguousarray(planes.transpose(0, 2, 1)).tobytes()


def unpack_columns(data: bytes, rows: int, cols: int) -> np.ndarray:
    """The (rows, cols) float32 array :func:`pack_columns` stored in ``data``.

    Raises ValueError when ``data`` is not ``rows * cols`` values."""
    if len(data) != 4 * rows * cols:
        raise ValueError(f"{len(data)} bytes do not hold {rows} x {cols} float32 values")
    planes = np.frombuffer(data, np.uint8).reshape(cols, 4, rows)
    diff = np.ascontiguousarray(planes.transpose(0, 2, 1)).view("<u4").reshape(cols, rows)
    bits = np.cumsum(diff, axis=1, dtype=np.uint32)
    return np.ascontiguousarray(bits.T).view("<f4")
