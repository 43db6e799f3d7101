"""Tournaments: every expert strategy against every learner strategy, times seeds.

:func:`run_tournament` claims and locks the run's directory, plays the matches with a
:class:`~harness.tournament.driver.TournamentDriver` (concurrently on Ray, the same results
whatever the number of CPUs or the order of completion) and writes what they give.

Output: ``<out>/<run-id>/{tournament.mcap, results.json, report.md, *.png}``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import ray

from harness.distributed.actors import init_ray
from harness.limits import check_memory_fits, check_recording_fits
from harness.outputs import (
    claim_run_dir,
    discard_run_dir,
    disk_full,
    first_missing,
    lock_run_dir,
    out_of_space,
    unlock_run_dir,
)
from harness.reporting.provenance import run_platform
from harness.reporting.tournament_report import write_tournament_report
from harness.tournament.config import TournamentConfig
from harness.tournament.driver import RECORDING, TournamentDriver, next_for_slot
from harness.tournament.records import RunFacts, TournamentResults
from harness.tournament.results import summarize
from harness.tournament.resume import ResumeState, load_resume_state
from recordings import write_atomic
from recordings.replay import replay_to_rrd

__all__ = ["RESULTS", "next_for_slot", "run_tournament"]

RESULTS = "results.json"
"""The run's results, written last: a run directory that has it holds a complete run."""


def run_tournament(
    cfg: TournamentConfig | None,
    *,
    progress: bool = True,
    overwrite: bool = False,
    out_dir: Path | None = None,
    resume: Path | str | None = None,
    runtime: dict[str, Any] | None = None,
    on_round: Any = None,
) -> TournamentResults:
    """Run the tournament and write its results, report and recording; returns the results
    (their ``out``: the run's directory).

    ``resume``: a run directory of an interrupted run to continue (its configuration is
    taken from its recording, see :mod:`harness.tournament.resume`, with ``runtime`` overrides of
    fields that do not change results: address, num_cpus, max_active). ``on_round(match_id, round)`` is
    called after every completed round (progress hooks, fault-injection tests).

    Faults: an evaluator that dies is restarted by Ray and its evaluation retried; when a
    match's expert or learner actor (or its node) dies, the round in flight is dropped,
    a new slot of actors re-learns the match's completed rounds and the round is
    submitted again (after :data:`~harness.tournament.driver.RETRY_DELAYS`), at most
    ``RETRIES_PER_ROUND`` times. Results do not change.

    Concurrent runs: a run locks its directory (:data:`~harness.outputs.LOCK`); another run of the same
    directory is refused with a one-line error, and runs without a ``run_id`` started in
    the same second get distinct directories.
    """
    state = None
    created = None
    if resume is not None:
        if not Path(resume).is_dir():
            raise ValueError(f"{str(resume)!r} is not a run directory")
        lock = lock_run_dir(Path(resume))
        try:
            state = load_resume_state(Path(resume))
        except BaseException as exc:
            unlock_run_dir(Path(resume), lock)
            if (full := disk_full(exc)) is not None:
                raise out_of_space(
                    full,
                    "the interrupted run is unchanged: free more space and run --resume again",
                ) from None
            raise
        # a key an older recording lacks takes the value it was played with (FORMER_DEFAULTS)
        cfg = TournamentConfig.from_dict({**state.config, **(runtime or {})})
        out = Path(resume)
    elif cfg is None:
        raise ValueError("run_tournament needs a configuration or a run directory to resume")
    else:
        # before anything is created: a recording that cannot fit is refused in one line
        check_recording_fits(cfg, Path(out_dir) if out_dir else Path(cfg.out) / cfg.run_id)
        check_memory_fits(cfg, cfg.num_cpus or os.cpu_count() or 1)
        if out_dir is None:
            out, created = claim_run_dir(
                Path(cfg.out), cfg.run_id, marker=RESULTS, overwrite=overwrite
            )
        else:
            out = Path(out_dir)
            created = first_missing(out.absolute())
            out.mkdir(parents=True, exist_ok=True)
        lock = lock_run_dir(out)
    try:
        return _run(cfg, out, created, state, progress=progress, on_round=on_round)
    finally:
        unlock_run_dir(out, lock)


def _run(
    cfg: TournamentConfig,
    out: Path,
    created: Path | None,
    state: ResumeState | None,
    *,
    progress: bool,
    on_round: Any,
) -> TournamentResults:
    """The tournament proper, in the locked run directory ``out``."""
    if progress:
        print("config: " + json.dumps(cfg.to_dict()), file=sys.stderr)
    driver = TournamentDriver(cfg, out, state, progress=progress, on_round=on_round)
    started = init_ray(cfg.address, cfg.num_cpus or None)
    t0 = time.perf_counter()
    try:
        n_messages = driver.play()
        wall = time.perf_counter() - t0
    except BaseException as exc:
        driver.stop()
        kept = state is not None or any(m.round for m in driver.matches)
        if not kept:  # nothing completed (e.g. a bad input found by an actor): no half-written run
            discard_run_dir(out, created, (RECORDING,))
        full = disk_full(exc)
        if full is not None:
            raise out_of_space(
                full,
                f"the run stopped; its recording keeps every completed round: "
                f"free space, then continue it with `lfd-arena tournament --resume "
                f"{out}`"
                if kept
                else "the run stopped before any round completed; nothing is kept",
            ) from None
        raise
    finally:
        if started:
            ray.shutdown()
    facts = RunFacts(
        wall_seconds=round(wall, 2),
        rounds_per_minute=round(driver.total_rounds / wall * 60, 2),
        cluster_cpus=driver.cpus,
        platform=run_platform(),
        recorded_messages=n_messages,
        actor_faults_recovered=driver.faults,
        resumed_rounds=None if state is None else state.completed_rounds,
    )
    results = summarize(cfg, [m.summary() for m in driver.matches])
    results = dataclasses.replace(results, run=facts)
    _write(cfg, out, results, state)
    return dataclasses.replace(results, out=out)


def _write(
    cfg: TournamentConfig, out: Path, results: TournamentResults, state: ResumeState | None
) -> None:
    """The report, then ``results.json`` (it marks a complete run), then the replay; a full
    disk: a one-line error saying what is kept and how to go on."""
    try:
        write_tournament_report(out, results)
        write_atomic(out / RESULTS, json.dumps(results.to_json(), indent=2, default=float))
    except OSError as exc:
        if (full := disk_full(exc)) is None:
            raise
        raise out_of_space(
            full,
            f"the recording is complete: free space, then write "
            f"the results with `lfd-arena tournament --resume {out}`",
        ) from None
    if state is not None:
        state.source.unlink(missing_ok=True)
    if cfg.record and cfg.replay:
        try:
            replay_to_rrd(out / RECORDING, out / "tournament.rrd", progress=False)
        except OSError as exc:
            if (full := disk_full(exc)) is None:
                raise
            raise out_of_space(
                full,
                f"the run is complete (results.json) but has no "
                f"replay: free space, then run `lfd-arena replay "
                f"{out / RECORDING}`",
            ) from None
