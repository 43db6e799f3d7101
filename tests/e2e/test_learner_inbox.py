"""What actually reaches the learner actor never says which demonstrations were modified.

A learner actor that writes down every payload it is handed (the type and fields of every
object, recursively) and then does its real work replaces the harness's learner actor in
a real tournament (with DAgger, the expert lying on its labels) and a real sweep on the
session's Ray instance. The test then reads what the actors received: trajectories with
their plain fields only, no modification record, nothing derived from the ground truth —
except the oracle's decisions, which are the oracle's by definition.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import ray

from components.types import Modification, PartitionDecision, Trajectory
from harness.distributed import actors
from harness.sweep import driver as sweep_driver
from harness.sweep import run as sweep
from harness.sweep.run import SweepConfig
from harness.tournament import driver as tournament_driver
from harness.tournament import run as tournament
from harness.tournament.config import TournamentConfig

INBOX = "LFD_ARENA_TEST_INBOX"

TRAJECTORY_FIELDS = {"obs", "acts", "rews", "id", "seed", "source", "terminated"}
"""The fields of a demonstration: nothing about how it was made beyond its generator."""


def describe(x, out: list) -> None:
    """Append (type name, field names) for ``x`` and everything inside it."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        out.append((type(x).__name__, sorted(f.name for f in dataclasses.fields(x))))
        if isinstance(x, Trajectory):
            out.append(("source", [x.source]))
        for f in dataclasses.fields(x):
            describe(getattr(x, f.name), out)
    elif isinstance(x, dict):
        out.append(("dict", sorted(map(str, x))))
        for v in x.values():
            describe(v, out)
    elif isinstance(x, (list, tuple)):
        for v in x:
            describe(v, out)
    elif isinstance(x, np.ndarray):
        out.append(("ndarray", []))
    else:
        out.append((type(x).__name__, []))


class _Spy(actors.LearnerActor.__ray_actor_class__):
    def _note(self, method: str, args, kwargs) -> None:
        seen: list = []
        describe([args, kwargs], seen)
        with open(os.environ[INBOX], "a") as f:
            f.write(json.dumps({"method": method, "seen": seen}) + "\n")

    def setup(self, *a, **k):
        self._note("setup", a, k)
        return super().setup(*a, **k)

    def play(self, *a, **k):
        self._note("play", a, k)
        return super().play(*a, **k)

    def restore(self, *a, **k):
        self._note("restore", a, k)
        return super().restore(*a, **k)

    def rollouts(self, *a, **k):
        self._note("rollouts", a, k)
        return super().rollouts(*a, **k)

    def sweep_fit(self, seed, name, *a, **k):
        self._note(f"sweep_fit:{name}", (seed, name, *a), k)
        return super().sweep_fit(seed, name, *a, **k)


def _spy(monkeypatch, tmp_path, module) -> str:
    path = str(tmp_path / "inbox.jsonl")
    monkeypatch.setenv(INBOX, path)
    spy = ray.remote(num_cpus=1, runtime_env={"env_vars": {INBOX: path}})(_Spy)
    monkeypatch.setattr(module, "LearnerActor", spy)
    return path


def _read(path: str) -> list[dict]:
    with open(path) as f:
        return [json.loads(line) for line in f]


def _check(calls: list[dict], allow_decisions: bool = False) -> set[str]:
    types = set()
    for call in calls:
        for name, fields in call["seen"]:
            types.add(name)
            assert name != Modification.__name__, call["method"]
            if name == Trajectory.__name__:
                assert set(fields) == TRAJECTORY_FIELDS, call["method"]
            if name == "source":
                assert fields[0] in {"heuristic", "dagger"}, call["method"]
            if name == PartitionDecision.__name__ and not allow_decisions:
                # a learner's own decisions come back on restore only
                assert call["method"] == "restore", call["method"]
    return types


def test_tournament_learner_receives_demonstrations_only(ray_session, tmp_path, monkeypatch):
    path = _spy(monkeypatch, tmp_path, tournament_driver)
    cfg = TournamentConfig.fast(
        rounds=2,
        expert_strategies=("fixed",),
        learner_strategies=("paper",),
        dagger=2,
        out=str(tmp_path / "out"),
        run_id="spy",
        record=False,
        replay=False,
    )
    tournament.run_tournament(cfg, progress=False)
    calls = _read(path)
    methods = {c["method"] for c in calls}
    assert {"setup", "play"} <= methods
    plays = [c for c in calls if c["method"] == "play"]
    assert len(plays) == 2 * len(cfg.seeds) * 2  # the played match and the reference
    types = _check(calls)
    assert Trajectory.__name__ in types  # the demonstrations did arrive, and were inspected
    # the DAgger rollouts came back labelled by the (lying) expert
    assert any(["source", ["dagger"]] in c["seen"] for c in plays)


def test_sweep_learner_receives_demonstrations_only(ray_session, tmp_path, monkeypatch):
    path = _spy(monkeypatch, tmp_path, sweep_driver)
    cfg = SweepConfig.fast(
        out=str(tmp_path / "out"),
        learners=("no-defence", "trusted-only", "defended", "repair", "oracle"),
        record=False,
        workers=1,
    )
    sweep.run_sweep(cfg, progress=False)
    calls = _read(path)
    fits = {c["method"] for c in calls if c["method"].startswith("sweep_fit:")}
    assert fits == {f"sweep_fit:{n}" for n in cfg.learners}
    _check([c for c in calls if c["method"] != "sweep_fit:oracle"])
    oracle = [c for c in calls if c["method"] == "sweep_fit:oracle"]
    assert oracle and _check(oracle, allow_decisions=True)
