"""Security properties, checked on real processes and files: what the local Ray instance
listens on, how model weights are loaded, and that reading a recording never unpickles."""

from __future__ import annotations

import ipaddress
import os
import pickle
import subprocess
import sys
import time

import psutil
import pytest

from harness.cli import LOOPBACK_ENV


def _listening(root: psutil.Process) -> set[tuple[str, int, str]]:
    found = set()
    procs = [root, *root.children(recursive=True)]
    pids = {p.pid: p for p in procs}
    for c in psutil.net_connections(kind="inet"):
        if c.status == psutil.CONN_LISTEN and c.pid in pids:
            try:
                name = pids[c.pid].name()
            except psutil.Error:
                name = "?"
            found.add((c.laddr.ip, c.laddr.port, name))
    return found


def _loopback(ip: str) -> bool:
    addr = ipaddress.ip_address(ip)
    mapped = getattr(addr, "ipv4_mapped", None)
    return (mapped or addr).is_loopback


def test_local_ray_instance_listens_on_loopback_only(tmp_path):
    """A real ``lfd-arena tournament`` with its own local Ray instance: every listening
    socket of the process tree (GCS, raylet, object manager, workers) is on 127.0.0.1."""
    env = {k: v for k, v in os.environ.items() if k not in (LOOPBACK_ENV, "RAY_ADDRESS")}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "tournament",
            "--fast",
            "--rounds",
            "1",
            "--out",
            str(tmp_path),
            "--run-id",
            "r",
            "-q",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
        text=True,
    )
    root = psutil.Process(proc.pid)
    seen: set[tuple[str, int, str]] = set()
    try:
        while proc.poll() is None:
            try:
                seen |= _listening(root)
            except psutil.Error:
                pass
            time.sleep(0.5)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = proc.stderr.read()
    assert proc.returncode == 0, err[-2000:]
    names = {name for _, _, name in seen}
    assert any("raylet" in n for n in names) and any("gcs" in n for n in names), seen
    outside = sorted(s for s in seen if not _loopback(s[0]))
    assert not outside, f"listening beyond loopback: {outside}"


def test_sb3_weights_are_never_unpickled(tmp_path, monkeypatch):
    """A real DQN zip for LunarLander: the default loader (``sb3:``) never calls
    ``torch.load`` (it reads the tensors without unpickling: components.torch_weights);
    SB3's own loader (``sb3-unpickle:``) loads every tensor file with
    ``torch.load(weights_only=True)``. tests/components/test_safe_expert.py has the
    zips with pickle payloads."""
    import numpy as np
    import torch
    from stable_baselines3 import DQN

    from components.experts import load_expert

    path = tmp_path / "dqn.zip"
    DQN("MlpPolicy", "LunarLander-v3", buffer_size=100).save(path)
    calls = []
    real = torch.load

    def spy(*args, **kwargs):
        calls.append(kwargs.get("weights_only"))
        return real(*args, **kwargs)

    monkeypatch.setattr(torch, "load", spy)
    expert = load_expert(f"sb3:{path}")
    assert calls == [], calls
    assert expert.predict(np.zeros((3, 8), np.float32)).shape == (3,)
    load_expert(f"sb3-unpickle:{path}")
    assert calls and all(w is True for w in calls), calls


@pytest.fixture
def no_unpickling(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a recording was unpickled")

    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "Unpickler", refuse)


def test_reading_a_recording_never_unpickles(tmp_path, heuristic_pool, no_unpickling, capsys):
    """Write a recording whose payloads include pickle bytes, read everything back (audit,
    every record): only protobuf decoding happens, so no code from the file can run."""
    from harness.cli import main
    from recordings.reader import open_recording
    from recordings.writer import RecordingWriter

    class Boom:
        def __reduce__(self):
            return (os.system, ("echo pwned > " + str(tmp_path / "pwned"),))

    payload = pickle.dumps(Boom())
    path = tmp_path / "run.mcap"
    with RecordingWriter(path, config={"note": payload.hex()}) as w:
        for t in heuristic_pool[:5]:
            w.write_demo(t, match=payload.decode("latin-1"), round=0)
    with open_recording(path) as rec:
        assert len(list(rec.demos())) == 5
        assert sum(1 for _ in rec.encoded_entries()) == 5
    assert main(["audit", str(path)]) == 0
    capsys.readouterr()
    assert not (tmp_path / "pwned").exists()


def test_rerun_viewer_binds_loopback(tmp_path):
    """The native viewer that ``replay --spawn`` opens gets ``--bind 127.0.0.1`` (Rerun
    binds 0.0.0.0 by default), and the installed CLI accepts that flag with a file."""
    import shutil

    from recordings.replay import viewer_command

    cmd = viewer_command(tmp_path / "run.rrd")
    i = cmd.index("--bind")
    assert cmd[i + 1] == "127.0.0.1" and cmd[-1].endswith("run.rrd")
    exe = shutil.which("rerun")
    if exe is None:
        pytest.skip("rerun CLI not installed")
    out = subprocess.run(
        [exe, "--bind", "127.0.0.1", "--help"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0 and "--bind" in out.stdout
