"""``lfd-arena sweep``: the paper's Table 1 (and Figure 3) on LunarLander.

For every seed, a clean pool of expert trajectories (and a small trusted clean set) is
generated; for every sigma the adversary modifies that fraction of the pool, a learner is
trained on the demonstrations, and the learned policy is evaluated on seeded episodes
disjoint from every training seed. The points run on the tournament's actors
(:mod:`harness.distributed.actors`: an expert per seed, ``--workers`` learners and as many
evaluators) on a local Ray instance by default, or on the cluster at ``--address``; each
point's result depends only on (seed, sigma, attack, learner), so the output does not
depend on the number of CPUs or the order in which points finish.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from harness.outputs import (
    disk_full,
    lock_run_dir,
    out_of_space,
    prepare_out_dir,
    unlock_run_dir,
)
from harness.reporting.sweep_report import write_sweep_report
from harness.sweep.config import RESUMABLE, SweepConfig, config_of_recording
from harness.sweep.driver import run_points
from harness.sweep.limits import check_sweep_fits
from harness.sweep.points import compact, first_points, kept_results, learner_fits, point_jobs
from harness.sweep.recording import (
    INTERRUPTED,
    RECORDING,
    KeptPoint,
    SweepRecorder,
    copy_complete,
    count_complete,
)
from harness.sweep.records import Job, PointKey, PointResult, SweepFit
from harness.sweep.results import SweepResults
from harness.sweep.summary import sweep_results
from harness.tournament.resume import recover_best
from recordings import write_atomic
from recordings.reader import open_recording

__all__ = [
    "RESUMABLE",
    "Job",
    "SweepConfig",
    "SweepResults",
    "first_points",
    "learner_fits",
    "point_jobs",
    "run_sweep",
]


def run_sweep(
    cfg: SweepConfig | None,
    *,
    progress: bool = True,
    resume: Path | str | None = None,
    runtime: dict[str, Any] | None = None,
) -> SweepResults:
    """Run every point, write the recording as points complete, then report.md, the plot
    and sweep.json (last: it marks a complete sweep).

    ``resume``: the output directory of an interrupted sweep (its recording holds the
    configuration and the completed points: only the others run; ``runtime``: values of
    :data:`RESUMABLE`). A full disk stops the sweep with :class:`~harness.outputs.OutOfSpace`;
    the completed points stay in the recording for ``--resume``.
    """
    if resume is not None:
        out = Path(resume)
        if not out.is_dir():
            raise ValueError(f"{str(out)!r} is not a sweep directory")
        if (out / "sweep.json").exists():
            raise ValueError(
                f"{str(out)!r} is a completed sweep (sweep.json exists); nothing to resume"
            )
        unknown = sorted(set(runtime or {}) - set(RESUMABLE))
        if unknown:
            raise ValueError(f"--resume takes only {', '.join(RESUMABLE)} besides the directory")
    else:
        assert cfg is not None
        out = Path(cfg.out)
        if (out / RECORDING).exists() and not (out / "sweep.json").exists() and not cfg.overwrite:
            raise ValueError(
                f"{str(out)!r} holds an interrupted sweep ({RECORDING} without "
                f"sweep.json); continue it with --resume {out} or pass --overwrite"
            )
        check_sweep_fits(cfg, out)  # before anything is created
        out = prepare_out_dir(out, marker="sweep.json", overwrite=cfg.overwrite)
    lock = lock_run_dir(out)
    source = None
    try:
        if resume is not None:
            try:
                source = recover_best(out, RECORDING, INTERRUPTED, count_complete)
            except OSError as exc:
                if (full := disk_full(exc)) is None:
                    raise
                raise out_of_space(
                    full,
                    "the interrupted sweep is unchanged: free more space and run --resume again",
                ) from None
            with open_recording(source) as rec:
                config = rec.run_config()
            if not config:
                raise ValueError(f"cannot resume: {source.name} has no run configuration")
            cfg = config_of_recording(config, out, runtime or {})
            check_sweep_fits(cfg, out)
        assert cfg is not None
        return _sweep(cfg, out, source, progress=progress)
    finally:
        unlock_run_dir(out, lock)


def _stopped(out: Path, kept: bool) -> str:
    """What a sweep stopped by a full disk keeps, and how to go on."""
    if not kept:
        return "the sweep stopped before any point was recorded; nothing is kept"
    return (
        f"the sweep stopped; its recording keeps every completed point: free space, then "
        f"continue it with `lfd-arena sweep --resume {out}`"
    )


@dataclasses.dataclass
class _Kept:
    """What a resumed sweep keeps of its interrupted run's recording."""

    points: dict[PointKey, PointResult] = dataclasses.field(default_factory=dict)
    trusted: dict[int, SweepFit] = dataclasses.field(default_factory=dict)
    """Seed -> its recorded trusted-only result."""
    seeds: set[int] = dataclasses.field(default_factory=set)
    """The seeds whose pool and trusted set are recorded."""


def _sweep(cfg: SweepConfig, out: Path, source: Path | None, *, progress: bool) -> SweepResults:
    if progress:
        print("config: " + json.dumps(dataclasses.asdict(cfg)), file=sys.stderr)
    jobs = point_jobs(cfg)
    t0 = time.perf_counter()
    recorder = SweepRecorder(out / RECORDING, dataclasses.asdict(cfg)) if cfg.record else None
    kept = _Kept()
    try:
        if source is not None and recorder is not None:
            kept = _copy_kept(cfg, source, recorder, jobs)
            if progress:
                print(f"resuming {out}: {len(kept.points)} completed points kept", file=sys.stderr)
        results = _run(cfg, jobs, kept, recorder, progress)
        n_messages = recorder.finish() if recorder is not None else None
    except BaseException as exc:
        stopped = _stopped_by(exc, out, recorder, source is not None)
        if stopped is None:
            raise
        raise stopped from None
    results.update(kept.points)
    # Deterministic order for every output, whatever order points finished in.
    ordered = [results[job.key] for job in jobs]
    doc = sweep_results(
        cfg,
        ordered,
        started=t0,
        resumed_points=len(kept.points) or None,
        recorded_messages=n_messages,
    )
    try:  # sweep.json last: it marks a complete sweep
        write_sweep_report(out, doc, ordered)
        write_atomic(out / "sweep.json", json.dumps(doc.to_json(), indent=2))
    except OSError as exc:
        if (full := disk_full(exc)) is None:
            raise
        raise out_of_space(full, _stopped(out, cfg.record)) from None
    if source is not None:
        source.unlink(missing_ok=True)
    return doc


def _copy_kept(cfg: SweepConfig, source: Path, recorder: SweepRecorder, jobs: list[Job]) -> _Kept:
    """Copy the complete seeds and points of an interrupted run's recording into the new
    one, and what the outputs need of its points of ``jobs``."""
    lcfg = cfg.actor_config().learner
    scorers: dict = {}  # seed -> the scorer of its recorded T_C (repair's decisions)
    kept = _Kept()

    def keep(kp: KeptPoint) -> None:
        fits = kept_results(kp, lcfg, scorers)
        for f in fits:
            if f.learner == "trusted-only":
                kept.trusted[kp.seed] = f
        kept.points[kp.key] = compact(kp.key, kp.attacked, fits)

    kept.seeds = copy_complete(source, recorder.writer, cfg.n_trajectories, cfg.n_trusted, keep)
    wanted = {job.key for job in jobs}
    kept.points = {k: v for k, v in kept.points.items() if k in wanted}
    return kept


def _run(
    cfg: SweepConfig, jobs: list[Job], kept: _Kept, recorder: SweepRecorder | None, progress: bool
) -> dict[PointKey, PointResult]:
    """The points of ``jobs`` not kept, on the actors, behind the progress bar."""
    bar = tqdm(
        total=sum(len(job.learners) for job in jobs),
        initial=sum(len(job.learners) for job in jobs if job.key in kept.points),
        desc="sweep (point, learner)",
        unit="eval",
        disable=not progress,
        file=sys.stderr,
    )
    try:
        todo = [job for job in jobs if job.key not in kept.points]
        if not todo:
            return {}
        return run_points(cfg, todo, bar, recorder, kept.seeds, kept.trusted)
    finally:
        bar.close()


def _stopped_by(
    exc: BaseException, out: Path, recorder: SweepRecorder | None, resumed: bool
) -> Exception | None:
    """After ``exc`` stopped the sweep: the recording closed as a valid file of what
    completed (for ``--resume``; removed when nothing completed), and the error to raise
    instead when the disk is full (None: ``exc`` itself)."""
    kept_any = resumed or (recorder is not None and recorder.points > 0)
    if recorder is not None:
        try:
            recorder.writer.finish()  # a valid file of what completed (for --resume)
        except OSError:
            pass  # the write that failed closed it: recoverable as it is
        if not kept_any:  # nothing completed: no half-written run
            (out / RECORDING).unlink(missing_ok=True)
    full = disk_full(exc)
    if full is None:
        return None
    return out_of_space(full, _stopped(out, kept_any))
