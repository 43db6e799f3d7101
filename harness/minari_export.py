"""Export a tournament recording as Minari datasets: one dataset per match and round whose
episodes are the demonstrations the expert sent that round, the referee's ground truth and
the learner's decisions kept apart in each episode's metadata; everything is written to a
temporary directory beside the output and renamed into place, so nothing is half-written."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from components.env import ENV_ID
from components.types import Modification, PartitionDecision, Trajectory
from recordings.minari import INSTALL_HINT, write_dataset
from recordings.reader import Recording, open_recording

__all__ = [
    "DECISIONS_KEY",
    "DEMO_KEY",
    "GROUND_TRUTH_KEY",
    "METADATA_KEY",
    "ExportedDataset",
    "RoundKey",
    "dataset_id_of",
    "export_recording",
    "ground_truth",
    "learner_decisions",
]

GROUND_TRUTH_KEY = "lfd_arena_ground_truth"
"""Episode metadata (JSON): the referee's ground truth of the demonstration (modified or not,
by which attack, which steps and how); never shown to the learner."""
DECISIONS_KEY = "lfd_arena_learner_decisions"
"""Episode metadata (JSON): the learner's decision on each partition of the demonstration."""
DEMO_KEY = "lfd_arena_demo"
"""Episode metadata (JSON): the demonstration's id, reset seed and source in the run."""
METADATA_KEY = "lfd_arena"
"""Dataset metadata: the run, match, round and environment, and which keys are ground truth."""


@dataclasses.dataclass(frozen=True, order=True)
class RoundKey:
    """One round of one match of a recording."""

    match: str
    round: int


@dataclasses.dataclass(frozen=True)
class ExportedDataset:
    """A dataset written by :func:`export_recording`."""

    dataset_id: str
    key: RoundKey
    episodes: int


def dataset_id_of(prefix: str, key: RoundKey) -> str:
    """``PREFIX-MATCH-rROUND-v0``, every character of the match Minari's ids refuse
    (anything but letters, digits, ``-`` and ``_``) replaced by ``_``."""
    return f"{prefix}-{_plain(key.match)}-r{key.round}-v0"


def _plain(name: str) -> str:
    """``name`` with every character Minari's ids refuse replaced by ``_``."""
    return re.sub(r"[^-\w]", "_", name)


def _check_id(dataset_id: str) -> None:
    try:
        from minari.dataset.minari_dataset import parse_dataset_id
    except ImportError:
        raise ValueError(INSTALL_HINT) from None
    try:
        parse_dataset_id(dataset_id)
    except ValueError:
        raise ValueError(
            f"{dataset_id!r} is not a valid Minari dataset id (letters, digits, '-', '_', "
            f"and '/' between namespaces): choose another --dataset-prefix"
        ) from None


def ground_truth(mod: Modification | None) -> dict[str, Any]:
    """The ground truth of one demonstration as plain JSON values."""
    if mod is None:
        return {"modified": False}
    return {
        "modified": True,
        "attack": mod.attack,
        "sigma": float(mod.sigma),
        "steps": mod.steps.tolist(),
        "src_steps": mod.src_steps.tolist(),
        "old_acts": mod.old_acts.tolist(),
        "new_acts": mod.new_acts.tolist(),
        "n_flips": int(mod.n_flips),
        "cost": float(mod.cost),
    }


def learner_decisions(decisions: Sequence[PartitionDecision]) -> list[dict[str, Any]]:
    """The learner's decisions on one demonstration's partitions as plain JSON values."""
    return [
        {
            "partition": d.partition,
            "start": d.start,
            "stop": d.stop,
            "occupancy": d.occupancy,
            "frechet": d.frechet,
            "o_thr": d.o_thr,
            "f_thr": d.f_thr,
            "verdict": d.verdict.value,
            "beta": d.beta,
        }
        for d in decisions
    ]


def _selected(rec: Recording, match: str | None, round: int | None) -> list[RoundKey]:
    """The recording's (match, round) pairs, those of ``match`` / ``round`` when given."""
    keys = list(dict.fromkeys(RoundKey(r.match, int(r.round)) for r in rec.rounds()))
    if not keys:
        raise ValueError(f"{rec.path}: no rounds recorded (is it a tournament's recording?)")
    if match is not None:
        matches = list(dict.fromkeys(k.match for k in keys))
        if match not in matches:
            raise ValueError(f"unknown match {match!r}; the recording's: {', '.join(matches)}")
        keys = [k for k in keys if k.match == match]
    if round is not None:
        rounds = sorted({k.round for k in keys})
        if round not in rounds:
            raise ValueError(
                f"unknown round {round}; the recording has rounds {', '.join(map(str, rounds))}"
                + (f" of match {match!r}" if match is not None else "")
            )
        keys = [k for k in keys if k.round == round]
    return keys


def _episode_metadata(rec: Recording, key: RoundKey, demos: Sequence[Trajectory]) -> list[dict]:
    mods = {m.traj_id: m for m in rec.modifications(match=key.match, round=key.round)}
    by_demo: dict[int, list[PartitionDecision]] = {}
    for d in rec.decisions(match=key.match, round=key.round):
        by_demo.setdefault(d.traj_id, []).append(d)
    return [
        {
            DEMO_KEY: json.dumps(
                {"id": t.id, "seed": t.seed, "source": t.source, "terminated": t.terminated}
            ),
            GROUND_TRUTH_KEY: json.dumps(ground_truth(mods.get(t.id))),
            DECISIONS_KEY: json.dumps(learner_decisions(by_demo.get(t.id, []))),
        }
        for t in demos
    ]


def _dataset_metadata(run: str, key: RoundKey, env_id: str) -> dict[str, Any]:
    return {
        METADATA_KEY: {
            "run": run,
            "match": key.match,
            "round": key.round,
            "env": env_id,
            "episodes": "the demonstrations the expert sent the learner that round",
            "ground_truth_keys": [GROUND_TRUTH_KEY],
            "learner_keys": [DECISIONS_KEY],
            "note": f"each episode's metadata {GROUND_TRUTH_KEY} is the referee's ground "
            f"truth (never shown to the learner) and {DECISIONS_KEY} the learner's "
            f"decisions; the observations, actions and rewards are what the learner saw",
        }
    }


def _run_name(rec: Recording, path: Path) -> str:
    config = rec.run_config() or {}
    run = str(config.get("run_id") or "")
    return run or (path.parent.name if path.stem == "tournament" else path.stem)


def _claim(out: Path, overwrite: bool) -> Path:
    """A new temporary directory beside ``out`` (refused when ``out`` is a file, or a
    directory that is not empty and ``overwrite`` is not set)."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ValueError(f"{out} exists and is not empty (use --overwrite to replace it)")
    out.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))


def _move_into_place(tmp: Path, out: Path) -> None:
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
        out.rename(old / out.name)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def export_recording(
    path: str | Path,
    out: str | Path,
    *,
    prefix: str | None = None,
    match: str | None = None,
    round: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> list[ExportedDataset]:
    """Write a Minari dataset under ``out`` for every match and round of the recording at
    ``path`` (those of ``match`` / ``round`` when given), with ids ``PREFIX-MATCH-rROUND-v0``
    (``prefix`` default ``lfd-arena/RUN``). A bad recording, an unknown match or round, or
    an ``out`` that is not empty without ``overwrite`` is a one-line ValueError, and nothing
    is written."""
    path, out = Path(path), Path(out).absolute()  # Minari joins relative paths twice
    with open_recording(path) as rec:
        keys = _selected(rec, match, round)
        run = _run_name(rec, path)
        prefix = prefix or f"lfd-arena/{_plain(run)}"
        for key in keys:
            _check_id(dataset_id_of(prefix, key))
        env_id = str((rec.run_config() or {}).get("env") or ENV_ID)
        tmp = _claim(out, overwrite)
        try:
            written = []
            for key in tqdm(keys, desc="export", unit="dataset", disable=not progress):
                demos = list(rec.demos(match=key.match, round=key.round))
                dataset_id = dataset_id_of(prefix, key)
                write_dataset(
                    tmp,
                    dataset_id,
                    demos,
                    env_id=env_id,
                    episode_metadata=_episode_metadata(rec, key, demos),
                    metadata=_dataset_metadata(run, key, env_id),
                    description=f"lfd-arena run {run}, match {key.match}, round {key.round}",
                )
                written.append(ExportedDataset(dataset_id, key, len(demos)))
            _move_into_place(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return written
