"""A real worker node dies mid-tournament: two nodes started with ``ray start`` (a head
and a worker, each its own raylet, on 127.0.0.1 with explicit ports), ``lfd-arena
tournament --address`` on them, and the worker node's raylet gets SIGKILL once matches
run on it. The tournament completes with the results and recorded records of an
uninterrupted run.

Loopback only: in cluster mode Ray replaces 127.0.0.1 by the machine's network address
(and then listens on every interface), so the two nodes and the driver run in a private
network namespace whose only interface is ``lo`` (``unshare --net``, the test is root;
skipped when that is not possible). There every node advertises 127.0.0.1, and every
listening socket of the namespace is checked to be on the loopback address.

Every process is found and stopped by its own pid (the ``ray start --block`` processes
and their descendants, the namespace's anchor): other Ray instances on the machine are
never touched, and ``ray stop`` (which stops every Ray process of the machine) is not used.
"""

from __future__ import annotations

import ipaddress
import json
import os
import random
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import pytest

from tests.reliability.faults import assert_same_run, recorded

RAY = str(Path(sys.executable).with_name("ray"))
WORKER_CPUS = 2
CLI = [sys.executable, "-m", "harness.cli"]
CONFIG = ["--fast", "--rounds", "4", "--dagger", "2", "-q"]
"""5 matches x 4 rounds: each of the 3 slots (one per CPU of the cluster) plays more than
one round on its node."""
ROUNDS = 20


def _free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _ports(n: int, taken: set[int]) -> list[int]:
    """``n`` consecutive free loopback ports (Ray's worker port ranges are ranges)."""
    rng = random.Random()
    for _ in range(500):
        base = rng.randrange(20_000, 60_000 - n)
        block = list(range(base, base + n))
        if not taken.intersection(block) and all(_free(p) for p in block):
            taken.update(block)
            return block
    raise RuntimeError("no free port range found")


class Netns:
    """A private network namespace with only a loopback interface, held by an anchor
    process (``unshare --net``); :meth:`cmd` runs a command inside it (``nsenter``)."""

    def __init__(self, tmp: Path) -> None:
        ready = tmp / "netns-ready"
        self.anchor = subprocess.Popen(
            [
                "unshare",
                "--net",
                "sh",
                "-c",
                f"ip link set lo up && touch {ready} && exec sleep 100000",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        deadline = time.monotonic() + 30
        while not ready.exists():
            if self.anchor.poll() is not None or time.monotonic() > deadline:
                err = self.anchor.stderr.read() if self.anchor.poll() is not None else "timeout"
                self.stop()
                pytest.skip(f"cannot create a private network namespace here ({err.strip()})")
            time.sleep(0.05)

    def cmd(self, *argv: str) -> list[str]:
        return ["nsenter", f"--net=/proc/{self.anchor.pid}/ns/net", "--", *argv]

    def listening(self) -> set[tuple[str, int]]:
        """Every listening TCP socket of the namespace, as (address, port); an IPv4 address
        mapped into IPv6 (``::ffff:127.0.0.1``) as the IPv4 address."""
        out = set()
        for table in ("tcp", "tcp6"):
            try:
                lines = Path(f"/proc/{self.anchor.pid}/net/{table}").read_text().splitlines()[1:]
            except OSError:
                continue
            for line in lines:
                local, state = line.split()[1], line.split()[3]
                if state != "0A":  # LISTEN
                    continue
                addr, port = local.split(":")
                raw = bytes.fromhex(addr)
                # /proc/net shows addresses as 32-bit words in host (little-endian) order
                raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
                ip = ipaddress.ip_address(raw)
                out.add((str(getattr(ip, "ipv4_mapped", None) or ip), int(port, 16)))
        return out

    def stop(self) -> None:
        if self.anchor.poll() is None:
            self.anchor.kill()
        self.anchor.wait(timeout=10)


class Node:
    """One ``ray start --block`` node: all of its processes descend from that process."""

    def __init__(self, ns: Netns, args: list[str], env: dict[str, str], log: Path) -> None:
        self.log = log
        self._fh = open(log, "w")
        self.proc = subprocess.Popen(
            ns.cmd(RAY, "start", "--block", *args),
            env=env,
            stdout=self._fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def processes(self) -> list[psutil.Process]:
        try:
            root = psutil.Process(self.proc.pid)
            return [root, *root.children(recursive=True)]
        except psutil.Error:
            return []

    def find(self, name: str) -> psutil.Process | None:
        for p in self.processes():
            try:
                if p.name() == name or (p.cmdline()[:1] and p.cmdline()[0].startswith(name)):
                    return p
            except psutil.Error:
                continue
        return None

    def actors(self) -> list[str]:
        out = []
        for p in self.processes():
            try:
                cmd = p.cmdline()
            except psutil.Error:
                continue
            if cmd and cmd[0].startswith("ray::"):
                out.append(cmd[0])
        return out

    def stop(self) -> None:
        """SIGTERM to ``ray start --block`` (it stops its node), then SIGKILL to whatever
        of its process tree is left, by pid."""
        procs = self.processes()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                pass
        for p in procs:
            try:
                if p.is_running():
                    p.kill()
            except psutil.Error:
                pass
        psutil.wait_procs(procs, timeout=10)
        self._fh.close()


def _node_args(ports: list[int], workers: list[int]) -> list[str]:
    node_manager, object_manager, agent, agent_grpc, runtime_env, metrics = ports
    return [
        "--node-ip-address=127.0.0.1",
        f"--node-manager-port={node_manager}",
        f"--object-manager-port={object_manager}",
        f"--dashboard-agent-listen-port={agent}",
        f"--dashboard-agent-grpc-port={agent_grpc}",
        f"--runtime-env-agent-port={runtime_env}",
        f"--metrics-export-port={metrics}",
        f"--min-worker-port={workers[0]}",
        f"--max-worker-port={workers[-1]}",
        "--object-store-memory=300000000",
        "--disable-usage-stats",
    ]


def _rounds_done(log: Path) -> int:
    done = [
        int(m.group(1)) for m in re.finditer(rf"(\d+)/{ROUNDS} \[", log.read_text(errors="replace"))
    ]
    return max(done, default=0)


@pytest.mark.slow
def test_worker_raylet_sigkilled_mid_tournament(tmp_path):
    # a multi-node cluster needs Ray's cluster mode (the test session's loopback-only
    # switch would refuse a second node). Ray 2.61 starts clusters with token
    # authentication: every process of this test (both nodes, the driver) gets the same
    # fresh token through the environment, so no token file is read or written.
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "RAY_ADDRESS")
    }
    env.update(
        RAY_AUTH_MODE="token",
        RAY_AUTH_TOKEN=secrets.token_hex(32),
        RERUN_ANALYTICS="false",
        RAY_USAGE_STATS_ENABLED="0",
    )

    # the uninterrupted run (its own local Ray instance)
    base = subprocess.run(
        [*CLI, "tournament", *CONFIG, "--out", str(tmp_path), "--run-id", "base"],
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert base.returncode == 0, base.stderr[-3000:]

    ns = Netns(tmp_path)
    taken: set[int] = set()
    (gcs,) = _ports(1, taken)
    head_ports, worker_ports = _ports(6, taken), _ports(6, taken)
    head_workers, worker_workers = _ports(40, taken), _ports(40, taken)
    # Ray's own directories of the two nodes (short paths: Ray's socket paths are bounded)
    temps = [Path(tempfile.mkdtemp(prefix="lfd-ray-")) for _ in range(2)]
    nodes: list[Node] = []
    sockets: set[tuple[str, int]] = set()
    try:
        head = Node(
            ns,
            [
                "--head",
                f"--port={gcs}",
                "--include-dashboard=false",
                "--num-cpus=1",
                f"--temp-dir={temps[0]}",
                *_node_args(head_ports, head_workers),
            ],
            env,
            tmp_path / "head.log",
        )
        nodes.append(head)
        address = f"127.0.0.1:{gcs}"
        deadline = time.monotonic() + 120
        while head.find("raylet") is None or head.find("gcs_server") is None:
            assert head.proc.poll() is None, head.log.read_text()[-3000:]
            assert time.monotonic() < deadline, head.log.read_text()[-3000:]
            time.sleep(0.5)
        worker = Node(
            ns,
            [
                f"--address={address}",
                f"--num-cpus={WORKER_CPUS}",
                f"--temp-dir={temps[1]}",
                *_node_args(worker_ports, worker_workers),
            ],
            env,
            tmp_path / "worker.log",
        )
        nodes.append(worker)
        while worker.find("raylet") is None:
            assert worker.proc.poll() is None, worker.log.read_text()[-3000:]
            assert time.monotonic() < deadline, worker.log.read_text()[-3000:]
            time.sleep(0.5)
        raylet = worker.find("raylet")
        args = raylet.cmdline()
        worker_id = next(a.split("=", 1)[1] for a in args if a.startswith("--node_id="))
        assert "--node_ip_address=127.0.0.1" in args, args
        time.sleep(3)  # the worker node registers with the GCS

        log = tmp_path / "faulty.log"
        killed = None
        with open(log, "w") as fh:
            proc = subprocess.Popen(
                ns.cmd(
                    *CLI,
                    "tournament",
                    *CONFIG[:-1],
                    "--address",
                    address,
                    "--out",
                    str(tmp_path),
                    "--run-id",
                    "faulty",
                ),
                env=env,
                stdout=subprocess.PIPE,
                stderr=fh,
                text=True,
            )
            try:
                deadline = time.monotonic() + 900
                while proc.poll() is None and time.monotonic() < deadline:
                    sockets |= ns.listening()
                    if killed is None:
                        on_worker = [
                            a
                            for a in worker.actors()
                            if a.startswith(("ray::LearnerActor", "ray::ExpertActor"))
                        ]
                        if _rounds_done(log) >= 1 and on_worker:
                            os.kill(raylet.pid, signal.SIGKILL)
                            killed = (_rounds_done(log), on_worker)
                    time.sleep(0.2)
                proc.communicate(timeout=60)
            finally:
                if proc.poll() is None:
                    proc.kill()
        err = log.read_text(errors="replace")
        assert killed is not None, "the worker node never held a match's actors"
        assert killed[0] < ROUNDS, "the tournament was over before the node died"
        assert proc.returncode == 0, err[-3000:]
        assert not raylet.is_running()
    finally:
        for node in reversed(nodes):
            node.stop()
        ns.stop()
        for t in temps:
            shutil.rmtree(t, ignore_errors=True)

    outside = sorted(s for s in sockets if not ipaddress.ip_address(s[0]).is_loopback)
    assert sockets and not outside, f"listening beyond loopback: {outside}"
    assert ("127.0.0.1", gcs) in sockets
    faulty = json.loads((tmp_path / "faulty" / "results.json").read_text())
    base_res = json.loads((tmp_path / "base" / "results.json").read_text())
    assert faulty["cluster_cpus"] == 1 + WORKER_CPUS
    assert faulty["actor_faults_recovered"] >= 1, "no match lost its actors"
    assert all(m["node"] != worker_id for m in faulty["matches"])  # all finished on the head
    assert_same_run(
        faulty,
        tmp_path / "faulty" / "tournament.mcap",
        base_res,
        recorded(tmp_path / "base" / "tournament.mcap"),
    )
