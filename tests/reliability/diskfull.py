"""Full disks for the reliability suite: a real tmpfs of a given size, and a file wrapper that
fails like a full disk at the recording writer's file layer.

``FullDisk`` behaves as a write to a nearly full file system does: the bytes that fit are
written, then ``OSError(ENOSPC)``; every later write fails the same way."""

from __future__ import annotations

import builtins
import contextlib
import errno
import os
import subprocess
from pathlib import Path

import pytest


class FullDisk:
    """A binary file with ``room`` bytes of free space left for it."""

    def __init__(self, fh, room: int) -> None:
        self._fh = fh
        self._room = int(room)

    def write(self, data) -> int:
        data = memoryview(data).cast("B")
        n = len(data)
        if n > self._room:
            if self._room > 0:
                self._fh.write(data[: self._room])
                self._room = 0
            self._fh.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._fh.write(data)
        self._room -= n
        return n

    def tell(self) -> int:
        return self._fh.tell()

    def flush(self) -> None:
        self._fh.flush()

    def fileno(self) -> int:
        return self._fh.fileno()

    def close(self) -> None:
        self._fh.close()

    @property
    def closed(self) -> bool:
        return self._fh.closed


def install_full_disk(room: int, name: str) -> None:
    """Make the recording writer of this process open files named ``name`` on a full disk
    with ``room`` bytes free (it opens its file with the module's ``open``)."""
    import recordings.writer as writer

    def fake_open(path, mode="r", *args, **kwargs):
        fh = builtins.open(path, mode, *args, **kwargs)
        return FullDisk(fh, room) if Path(path).name == name and "w" in mode else fh

    writer.open = fake_open  # shadows the builtin inside recordings.writer only


def uninstall_full_disk() -> None:
    import recordings.writer as writer

    if "open" in vars(writer):
        del writer.open


def recorder_on_full_disk(room: int):
    """A RecorderActor whose ``tournament.mcap`` is on a disk with ``room`` bytes free (the
    writer's file layer in the recorder's own process fails with ENOSPC)."""
    import ray

    from harness.distributed.recorder import Recorder

    class FullDiskRecorder(Recorder):
        def __init__(self, path, *args, **kwargs):
            install_full_disk(room, Path(path).name)
            super().__init__(path, *args, **kwargs)

    # the recorder runs in a Ray worker, which cannot import this test module: send it by value
    import sys

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    return ray.remote(num_cpus=0)(FullDiskRecorder)


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(cmd), capture_output=True, text=True, timeout=60, check=False)


@contextlib.contextmanager
def tmpfs(path: Path, size_kb: int):
    """A real tmpfs of ``size_kb`` KiB mounted at ``path`` for the block (skips the test
    when this machine does not let the test mount one); unmounted afterwards."""
    path.mkdir(parents=True, exist_ok=True)
    proc = _run("mount", "-t", "tmpfs", "-o", f"size={int(size_kb)}k,mode=0755", "tmpfs", str(path))
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({(proc.stderr or proc.stdout).strip()})")
    try:
        yield path
    finally:
        if _run("umount", str(path)).returncode != 0:
            _run("umount", "-l", str(path))


def resize(path: Path, size_kb: int) -> None:
    """Give the tmpfs at ``path`` a new size (frees space without touching its files)."""
    proc = _run("mount", "-o", f"remount,size={int(size_kb)}k", str(path))
    assert proc.returncode == 0, proc.stderr


def free_bytes(path: Path) -> int:
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize
