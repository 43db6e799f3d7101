"""Helpers of the reliability suite: find and kill real Ray worker processes, compare runs."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import psutil

from harness.tournament.config import TournamentConfig
from harness.tournament.records import TournamentResults

# small enough for the default suite, with more rounds than matches in flight
CONFIG = dict(rounds=3, replay=False, dagger=2)
FAST_ARGV = ("tournament", "--fast", "--rounds", "3", "--dagger", "2")
"""The same tournament's ``lfd-arena`` arguments (the replay left to each caller)."""


def fast_config(**kw) -> TournamentConfig:
    return TournamentConfig.fast(**{**CONFIG, **kw})


def ray_processes(title: str) -> list[psutil.Process]:
    """Ray worker processes of this test session's local instance (descendants of this
    process, never another run's) whose title starts with ``ray::<title>`` (Ray names a
    worker ``ray::Class`` when idle and ``ray::Class.method`` while it runs that method)."""
    found = []
    for p in psutil.Process().children(recursive=True):
        try:
            cmd = p.cmdline()
        except psutil.Error:
            continue
        if cmd and cmd[0].startswith(f"ray::{title}"):
            p.info = {"cmdline": cmd}
            found.append(p)
    return found


class Killer(threading.Thread):
    """Kills (SIGKILL) the first process titled ``ray::<title>`` it sees, once."""

    def __init__(self, title: str, timeout: float = 300.0) -> None:
        super().__init__(daemon=True)
        self.title, self.timeout = title, timeout
        self.killed: list[str] = []
        self._halt = threading.Event()

    def run(self) -> None:
        end = time.monotonic() + self.timeout
        while not self._halt.is_set() and time.monotonic() < end:
            for p in ray_processes(self.title):
                try:
                    name = p.info["cmdline"][0]
                    os.kill(p.pid, signal.SIGKILL)
                except (ProcessLookupError, psutil.Error):
                    continue
                self.killed.append(name)
                return
            time.sleep(0.005)

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5)


def comparable(results: TournamentResults | dict) -> list[dict]:
    """Per-match results (as results.json writes them) without the node each match ran on."""
    doc = results.to_json() if isinstance(results, TournamentResults) else results
    return [{k: v for k, v in m.items() if k != "node"} for m in doc["matches"]]


def recorded(path: Path) -> dict:
    """What a recording holds, as sorted lists, to compare two runs and spot duplicates."""
    from recordings.reader import open_recording

    with open_recording(path) as rec:
        return {
            "rounds": sorted(
                (o.match, o.round, o.sigma, o.winner, o.mean_reward) for o in rec.rounds()
            ),
            "decisions": sorted(
                (
                    d.match,
                    d.round,
                    d.traj_id,
                    d.partition,
                    d.verdict.value,
                    d.beta,
                    d.occupancy,
                    d.frechet,
                )
                for d in rec.decisions()
            ),
            "episodes": sorted((e.match, e.round, e.seed, e.ret) for e in rec.eval_episodes()),
            "demos": sorted((e.match, e.round, e.record.id) for e in rec.entries("/demos")),
            "modifications": sorted(
                (e.match, e.round, e.record.traj_id) for e in rec.entries("/modifications")
            ),
            "pool": sorted((e.match, e.role, e.record.id) for e in rec.entries("/pool/clean")),
            "events": sorted((e.match, e.record.event) for e in rec.entries("/matches")),
        }


def assert_same_run(
    results: TournamentResults | dict,
    mcap: Path,
    want_results: TournamentResults | dict,
    want_recorded: dict,
) -> None:
    """The per-match results and every recorded record equal the reference run's (sorted
    lists: a missing or duplicated record shows)."""
    assert comparable(results) == comparable(want_results)
    got = recorded(mcap)
    for key, want in want_recorded.items():
        assert got[key] == want, key


def run_killing(title: str, out: Path) -> TournamentResults:
    """A fast tournament while a :class:`Killer` SIGKILLs the first ``ray::<title>`` worker."""
    from harness.tournament.run import run_tournament

    killer = Killer(title)
    killer.start()
    try:
        res = run_tournament(fast_config(), progress=False, out_dir=out)
    finally:
        killer.stop()
    assert killer.killed, f"no ray::{title} process was seen to kill"
    return res
