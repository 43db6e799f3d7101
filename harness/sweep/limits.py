"""How large a sweep's recording and memory will be, estimated before any work starts, and
the refusal of a sweep whose estimate does not fit (the sweep's counterpart of
:mod:`harness.limits`).

The recording holds each seed's pool and T_C once, and per point (seed, sigma, attack) its
demonstrations (references to the seed's pool plus what the attack changed), their
modifications, the decisions of every variant that decides
partitions, every variant's evaluation episodes and statistics, the round outcome and two
match events (:mod:`harness.sweep.recording`). The counts follow from the configuration
(the modifications: at most every demonstration of a point with sigma > 0); each kind's
mean size on disk was measured on a sweep of every attack at the default sizes
(:data:`SWEEP_MESSAGE_BYTES`, :data:`harness.limits.MESSAGE_OVERHEAD` besides).

The memory is each process's own (:data:`harness.limits.PROCESS_MIB`) plus what the sweep's
scheduler lets them hold at once: one expert at a time with its seed's pool, the points
attacked and not yet recorded (fewer than ``2 W + 2`` when the next seed's expert starts,
plus that seed's points), and per learner actor one fit's demonstrations and working set.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path

from harness.limits import (
    MESSAGE_OVERHEAD,
    PROCESS_MIB,
    TRAJECTORY_BYTES,
    MemoryEstimate,
    refuse_memory,
    refuse_recording,
)
from harness.sweep.config import N_PARTS, SweepConfig
from harness.sweep.points import point_jobs

__all__ = [
    "DECIDING",
    "FIT_BYTES_PER_TRAJECTORY",
    "SWEEP_MESSAGE_BYTES",
    "SweepRecordingEstimate",
    "check_sweep_fits",
    "estimate_sweep_memory",
    "estimate_sweep_recording",
]

SWEEP_MESSAGE_BYTES: dict[str, int] = {
    "trajectory": 5_300,
    "demo": 760,
    "modification": 183,
    "decision": 13,
    "episode": 1_052,
    "stats": 398,
    "round": 18,
    "match": 6,
}
"""Mean size on disk (in zstd chunks of one kind) of each kind of message in the recording
of the sweep of every attack behind ``results/sweep-guard`` (10 seeds, 190 points, 300
heuristic demonstrations a point, 50 evaluation episodes a variant), rewritten in format
version 2 (166 MB; 536 MB in version 1)."""
DECIDING = ("defended", "robust", "partition-rule", "repair", "guarded")
"""The variants whose partition decisions are recorded (the oracle's are the ground truth,
and are not)."""


@dataclasses.dataclass(frozen=True)
class SweepRecordingEstimate:
    """Messages of each kind a sweep will record, and the bytes they come to."""

    points: int
    messages: dict[str, int]
    bytes: int

    @property
    def megabytes(self) -> float:
        return self.bytes / 1e6


def estimate_sweep_recording(cfg: SweepConfig) -> SweepRecordingEstimate:
    """The recording of ``cfg`` (every point), before it is run."""
    jobs = point_jobs(cfg)
    n = cfg.n_trajectories
    seeds = len(dict.fromkeys(j.seed for j in jobs))
    variants = sum(len(j.learners) for j in jobs)
    messages = {
        "trajectory": seeds * (n + cfg.n_trusted),
        "demo": len(jobs) * n,
        "modification": sum(n for j in jobs if j.key.sigma > 0),
        "decision": sum(n * N_PARTS * sum(v in DECIDING for v in j.learners) for j in jobs),
        "episode": variants * cfg.n_eval,
        "stats": variants,
        "round": len(jobs),
        "match": 2 * len(jobs),
    }
    size = sum((SWEEP_MESSAGE_BYTES[k] + MESSAGE_OVERHEAD) * c for k, c in messages.items())
    return SweepRecordingEstimate(len(jobs), messages, size)


FIT_BYTES_PER_TRAJECTORY = 400_000
"""What a learner actor's fit holds per demonstration of its point beyond the trajectory
itself (scores, partition datasets, training tensors): a learner actor's peak above its
own memory came to about 0.21 MiB a demonstration on a sweep of 300 a point and 0.39 MiB
on one of 1,000 (``python -m harness.bench.sweep_memory``); the larger is taken."""


def estimate_sweep_memory(cfg: SweepConfig) -> MemoryEstimate:
    """The peak resident memory of ``cfg``'s driver and actors: every process's own memory
    plus the data the scheduler lets them hold at once (see the module docstring)."""
    jobs = point_jobs(cfg)
    workers = max(1, min(cfg.workers, len(jobs) * len(cfg.learners)))
    processes = {"driver": 1, "expert": 1, "learner": workers, "evaluator": workers}
    n = cfg.n_trajectories
    per_seed = max(Counter(j.seed for j in jobs).values())
    held = 2 * workers + 2 + per_seed  # points attacked and not recorded
    trajectories = (
        2 * held * n  # the driver's copy and the object store's
        + n
        + cfg.n_trusted  # the expert's pool
        + workers * (n + cfg.n_trusted)  # each learner's fit
    )
    data = trajectories * TRAJECTORY_BYTES + workers * n * FIT_BYTES_PER_TRAJECTORY
    data_mib = data / (1 << 20)
    own = sum(PROCESS_MIB[k] * c for k, c in processes.items())
    return MemoryEstimate(processes, data_mib, own + data_mib)


def check_sweep_fits(cfg: SweepConfig, out: Path) -> None:
    """Refuse (a one-line ValueError) a sweep whose recording (when it records) or memory
    is estimated over its bound or what this machine offers (see
    :func:`harness.limits.refuse_recording` and :func:`harness.limits.refuse_memory`)."""
    if cfg.record:
        est = estimate_sweep_recording(cfg)
        refuse_recording(
            est.bytes,
            f"the recording of this sweep is estimated at {est.megabytes:,.0f} MB "
            f"({est.points} points)",
            "sweep fewer seeds, sigmas, attacks or demonstrations",
            cfg.max_recording_mb,
            out,
        )
    refuse_memory(
        estimate_sweep_memory(cfg),
        "this sweep",
        "use fewer demonstrations a point or fewer --workers",
        cfg.max_memory_mb,
        cfg.address,
    )
