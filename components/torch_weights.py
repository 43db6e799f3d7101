"""Read a ``torch.save``'d state dict of plain tensors without unpickling anything.

A file written by ``torch.save`` (the zip format of torch >= 1.6) holds ``PREFIX/data.pkl``,
a pickle describing the dict, and one raw little-endian buffer per storage under
``PREFIX/data/KEY``. :func:`read_state_dict` walks the pickle's opcodes with
:func:`pickletools.genops` (a parser: it imports nothing and calls nothing) and interprets
only what a state dict of tensors uses: strings, numbers, tuples, dicts, the globals
``collections.OrderedDict``, ``torch._utils._rebuild_tensor_v2`` and ``torch.*Storage``,
each recognised by name and never imported. Anything else (another global, another opcode,
a storage that is not in the file or too short) is refused with :class:`WeightsError`.
Tensors come back as numpy arrays.
"""

from __future__ import annotations

import dataclasses
import io
import math
import pickletools
import re
import zipfile
import zlib
from typing import Any

import numpy as np

__all__ = ["MAX_ENTRY_BYTES", "ZIP_ERRORS", "WeightsError", "read_entry", "read_state_dict"]

MAX_ENTRY_BYTES = 256 * 2**20
"""Largest zip entry read (a LunarLander MLP's weights are a few hundred kB)."""

_STORAGE_DTYPES = {
    "FloatStorage": "f4",
    "DoubleStorage": "f8",
    "HalfStorage": "f2",
    "LongStorage": "i8",
    "IntStorage": "i4",
    "ShortStorage": "i2",
    "CharStorage": "i1",
    "ByteStorage": "u1",
    "BoolStorage": "?",
}
_ORDERED_DICT = ("collections", "OrderedDict")
_REBUILD_TENSOR = ("torch._utils", "_rebuild_tensor_v2")
_ALLOWED_GLOBALS = {_ORDERED_DICT, _REBUILD_TENSOR} | {("torch", n) for n in _STORAGE_DTYPES}
_PUSH_ARG = {
    "BINUNICODE",
    "SHORT_BINUNICODE",
    "BINUNICODE8",
    "UNICODE",
    "BININT",
    "BININT1",
    "BININT2",
    "LONG1",
    "BINFLOAT",
}
_CONSTANTS = {"NONE": None, "NEWTRUE": True, "NEWFALSE": False}
_STORAGE_KEY = re.compile(r"[0-9A-Za-z_]+")


class WeightsError(ValueError):
    """A weights file that is not a plain state dict of tensors."""


@dataclasses.dataclass(frozen=True)
class _Global:
    module: str
    name: str


@dataclasses.dataclass(frozen=True)
class _Storage:
    dtype: str
    key: str
    numel: int


_MARK = object()

ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError)
"""What reading a damaged, encrypted or oddly compressed zip entry raises."""


def read_entry(zf: zipfile.ZipFile, name: str) -> bytes:
    """One entry of a zip, refusing one that unpacks to more than :data:`MAX_ENTRY_BYTES`."""
    info = zf.getinfo(name)
    if info.file_size > MAX_ENTRY_BYTES:
        raise WeightsError(f"its entry {name!r} is {info.file_size} bytes, too large")
    with zf.open(info) as f:
        return f.read(MAX_ENTRY_BYTES + 1)[:MAX_ENTRY_BYTES]


def read_state_dict(blob: bytes) -> dict[str, np.ndarray]:
    """The tensors of a ``torch.save``'d state dict, by name (see the module docstring)."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(blob))
    except zipfile.BadZipFile:
        raise WeightsError("it is not in torch's zip format") from None
    try:
        with zf:
            return _read_open(zf)
    except ZIP_ERRORS as exc:
        raise WeightsError(f"it is a damaged zip ({exc})") from None


def _read_open(zf: zipfile.ZipFile) -> dict[str, np.ndarray]:
    """The state dict of an open ``torch.save`` zip."""
    pickles = [n for n in zf.namelist() if n.endswith("data.pkl") and n.count("/") <= 1]
    if len(pickles) != 1 or not (pickles[0] == "data.pkl" or pickles[0].endswith("/data.pkl")):
        raise WeightsError("it has no single data.pkl")
    prefix = pickles[0][: -len("data.pkl")]
    names = set(zf.namelist())
    order = "<"
    if prefix + "byteorder" in names:
        order = {b"little": "<", b"big": ">"}.get(read_entry(zf, prefix + "byteorder"), "")
        if not order:
            raise WeightsError("its byteorder entry is neither 'little' nor 'big'")
    buffers: dict[str, np.ndarray] = {}
    left = [MAX_ENTRY_BYTES]  # bytes the tensors may still take (views can repeat a storage)

    def rebuild(s: _Storage, offset: Any, size: Any, stride: Any) -> np.ndarray:
        if s.key not in buffers:
            name = f"{prefix}data/{s.key}"
            if name not in names:
                raise WeightsError(f"its storage {s.key!r} is missing")
            dtype = np.dtype(order + s.dtype)
            raw = read_entry(zf, name)
            if len(raw) < s.numel * dtype.itemsize:
                raise WeightsError(f"its storage {s.key!r} is shorter than declared")
            buffers[s.key] = np.frombuffer(raw, dtype=dtype, count=s.numel)
        tensor = _tensor(buffers[s.key], offset, size, stride, left[0])
        left[0] -= tensor.nbytes
        return tensor

    state = _interpret(read_entry(zf, pickles[0]), rebuild)
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, np.ndarray) for k, v in state.items()
    ):
        raise WeightsError("it is not a dict of tensors")
    return state


def _interpret(data: bytes, rebuild) -> Any:
    """Run the opcodes of a state-dict pickle on plain values (see the module docstring)."""
    stack: list[Any] = []
    memo: dict[int, Any] = {}
    try:
        ops = list(pickletools.genops(data))
    except Exception as exc:  # genops raises ValueError and others on a malformed pickle
        raise WeightsError(f"its data.pkl is malformed ({exc})") from None
    try:
        for op, arg, _ in ops:
            name = op.name
            if name in ("PROTO", "FRAME"):
                continue
            if name == "STOP":
                break
            _step(name, arg, stack, memo, rebuild)
    except (IndexError, KeyError, TypeError) as exc:
        raise WeightsError(f"its data.pkl is not a plain state dict ({exc!r})") from None
    if len(stack) != 1:
        raise WeightsError("its data.pkl does not describe one object")
    return stack[0]


def _pop_mark(stack: list[Any]) -> list[Any]:
    i = len(stack) - 1
    while stack[i] is not _MARK:
        i -= 1
    items = stack[i + 1 :]
    del stack[i:]
    return items


def _step(name: str, arg: Any, stack: list[Any], memo: dict[int, Any], rebuild) -> None:
    if name in _PUSH_ARG:
        stack.append(arg)
    elif name in _CONSTANTS:
        stack.append(_CONSTANTS[name])
    elif name == "MARK":
        stack.append(_MARK)
    elif name == "EMPTY_TUPLE":
        stack.append(())
    elif name == "EMPTY_DICT":
        stack.append({})
    elif name in ("TUPLE1", "TUPLE2", "TUPLE3"):
        n = int(name[-1])
        items = tuple(stack[-n:])
        del stack[-n:]
        stack.append(items)
    elif name == "TUPLE":
        stack.append(tuple(_pop_mark(stack)))
    elif name in ("BINPUT", "LONG_BINPUT"):
        memo[arg] = stack[-1]
    elif name == "MEMOIZE":
        memo[len(memo)] = stack[-1]
    elif name in ("BINGET", "LONG_BINGET"):
        stack.append(memo[arg])
    elif name in ("GLOBAL", "STACK_GLOBAL"):
        if name == "GLOBAL":
            module, _, qual = str(arg).partition(" ")
        else:
            qual, module = stack.pop(), stack.pop()
        if (module, qual) not in _ALLOWED_GLOBALS:
            raise WeightsError(f"its data.pkl refers to {module}.{qual}, not a tensor")
        stack.append(_Global(str(module), str(qual)))
    elif name == "BINPERSID":
        stack.append(_persistent(stack.pop()))
    elif name == "REDUCE":
        args = stack.pop()
        stack.append(_reduce(stack.pop(), args, rebuild))
    elif name == "SETITEM":
        value = stack.pop()
        key = stack.pop()
        _dict(stack[-1])[key] = value
    elif name == "SETITEMS":
        items = _pop_mark(stack)
        target = _dict(stack[-1])
        for key, value in zip(items[::2], items[1::2], strict=True):
            target[key] = value
    elif name == "BUILD":
        state = stack.pop()
        # an OrderedDict's attributes: a state dict's _metadata (module versions)
        if not (isinstance(stack[-1], dict) and isinstance(state, dict)):
            raise WeightsError("its data.pkl sets attributes of something not a dict")
        if set(state) - {"_metadata"}:
            raise WeightsError(f"its data.pkl sets attributes {sorted(map(str, state))}")
    else:
        raise WeightsError(f"its data.pkl uses the pickle opcode {name}, not read here")


def _dict(obj: Any) -> dict:
    if not isinstance(obj, dict):
        raise WeightsError("its data.pkl sets items of something not a dict")
    return obj


def _persistent(pid: Any) -> _Storage:
    ok = (
        isinstance(pid, tuple)
        and len(pid) == 5
        and pid[0] == "storage"
        and isinstance(pid[1], _Global)
        and pid[1].name in _STORAGE_DTYPES
        and isinstance(pid[2], str)
        and _STORAGE_KEY.fullmatch(pid[2]) is not None
        and isinstance(pid[4], int)
        and pid[4] >= 0
    )
    if not ok:
        raise WeightsError("its data.pkl refers to something other than a tensor storage")
    return _Storage(_STORAGE_DTYPES[pid[1].name], pid[2], pid[4])


def _reduce(fn: Any, args: Any, rebuild) -> Any:
    if not isinstance(fn, _Global) or not isinstance(args, tuple):
        raise WeightsError("its data.pkl calls something other than a known constructor")
    if (fn.module, fn.name) == _ORDERED_DICT and args == ():
        return {}
    if (fn.module, fn.name) == _REBUILD_TENSOR and len(args) in (6, 7):
        src, offset, size, stride, _requires_grad, hooks = args[:6]
        if not isinstance(src, _Storage) or hooks != {}:
            raise WeightsError("its data.pkl rebuilds a tensor with hooks or no storage")
        return rebuild(src, offset, size, stride)
    raise WeightsError(f"its data.pkl calls {fn.module}.{fn.name} with unexpected arguments")


def _tensor(buf: np.ndarray, offset: Any, size: Any, stride: Any, budget: int) -> np.ndarray:
    """The tensor ``buf.as_strided(size, stride, offset)``, copied, if within ``budget`` bytes."""
    ints = (offset, *size, *stride) if isinstance(size, tuple) and isinstance(stride, tuple) else ()
    if not ints or len(size) != len(stride) or not all(isinstance(i, int) and i >= 0 for i in ints):
        raise WeightsError("its data.pkl has a tensor of unreadable shape")
    if math.prod(size) * buf.itemsize > budget:
        raise WeightsError(f"its tensors exceed {MAX_ENTRY_BYTES} bytes")
    if any(n == 0 for n in size):
        return np.zeros(size, dtype=buf.dtype.newbyteorder("="))
    last = offset + sum((n - 1) * s for n, s in zip(size, stride, strict=True))
    if last >= len(buf):
        raise WeightsError("its data.pkl has a tensor beyond the end of its storage")
    if not size:  # a 0-d tensor (as_strided reads an empty shape as "keep the shape")
        return np.array(buf[offset], dtype=buf.dtype.newbyteorder("="))
    view = np.lib.stride_tricks.as_strided(
        buf[offset:], shape=size, strides=[s * buf.itemsize for s in stride], writeable=False
    )
    return np.ascontiguousarray(view, dtype=buf.dtype.newbyteorder("="))
