"""How large a tournament's recording and memory will be, estimated before any work starts,
and the refusal of a run whose estimate does not fit.

The recording holds, per match: the expert's pool and T_C (whole for a seed's first match,
references to it for the seed's others), per round the demonstrations (references to the
pool plus the rows an attack changed) and the DAgger rollouts (whole) with their
modifications and partition decisions, the round's outcome and its evaluation episodes,
and the final evaluation. The counts follow from the configuration exactly; the size of a
message does not (a trajectory's bytes grow with its length, a demonstration's with what
its attack changed), so each kind is given its mean size on disk, compressed, measured on a
default run of the heuristic expert (:data:`MESSAGE_BYTES`), plus the file's bytes per
message besides (:data:`MESSAGE_OVERHEAD`). The estimate is checked against real
recordings in the tests.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

from harness.tournament.config import TournamentConfig

__all__ = [
    "MESSAGE_BYTES",
    "MESSAGE_OVERHEAD",
    "PROCESS_MIB",
    "TRAJECTORY_BYTES",
    "MemoryEstimate",
    "RecordingEstimate",
    "check_memory_fits",
    "check_recording_fits",
    "estimate_memory",
    "estimate_recording",
    "refuse_memory",
    "refuse_recording",
]

MESSAGE_BYTES: dict[str, int] = {
    "trajectory": 5_300,
    "copy": 7,
    "demo": 402,
    "modification": 317,
    "decision": 22,
    "round": 26,
    "episode": 1_070,
    "match": 5,
}
"""Mean size on disk (in zstd chunks of one kind) of each kind of message, measured on the
default tournament's recording (10 seeds, 100 matches of 8 rounds) rewritten in format
version 2: a whole trajectory of about 230 steps (a seed's pool and T_C once, the DAgger
rollouts), a reference to one (``copy``: the pool and T_C of a seed's other matches), a
demonstration (a reference plus the rows its attack changed, over the default attacks), an
evaluation episode's x/y path."""
MESSAGE_OVERHEAD = 40
"""The file's bytes per message besides its data (the message record's header, the chunk's
message index, the summary), measured on that recording."""


@dataclasses.dataclass(frozen=True)
class RecordingEstimate:
    """Messages of each kind a tournament will record, and the bytes they come to."""

    matches: int
    messages: dict[str, int]
    bytes: int

    @property
    def megabytes(self) -> float:
        return self.bytes / 1e6


def estimate_recording(cfg: TournamentConfig) -> RecordingEstimate:
    """The recording of ``cfg`` (every match played to its end), before it is run."""
    seeds = len(cfg.seeds)
    played = len(cfg.expert_strategies) * len(cfg.learner_strategies) * seeds
    references = seeds if cfg.references else 0
    matches = played + references
    sent = cfg.n_demos + cfg.dagger  # trajectories the learner decides per round
    rounds = matches * cfg.rounds
    # at most every sent trajectory modified (a reference match modifies none)
    modified = played * cfg.rounds * sent
    clean = cfg.n_pool + cfg.n_trusted
    messages = {
        "trajectory": seeds * clean + rounds * cfg.dagger,
        "copy": (matches - seeds) * clean,
        "demo": rounds * cfg.n_demos,
        "modification": modified,
        "decision": rounds * sent * cfg.n_partitions,
        "round": rounds,
        # per round and final; a reference match's trusted-only policy is evaluated too
        "episode": rounds * cfg.n_eval + (matches + references) * cfg.n_final_eval,
        "match": 2 * matches,
    }
    size = sum((MESSAGE_BYTES[k] + MESSAGE_OVERHEAD) * n for k, n in messages.items())
    return RecordingEstimate(matches, messages, size)


def check_recording_fits(cfg: TournamentConfig, out: Path) -> RecordingEstimate:
    """Refuse (a one-line ValueError) a recorded run whose estimated recording exceeds
    ``cfg.max_recording_mb`` when set, else the free space of the file system that ``out``
    (the run directory, or its nearest existing parent) is on. A place that cannot hold a
    run at all (a file, a directory this process may not write, a file system without a
    size such as ``/proc``) is left to the writer, which names it."""
    est = estimate_recording(cfg)
    if cfg.record:
        refuse_recording(
            est.bytes,
            f"the recording of this tournament is estimated at {est.megabytes:,.0f} MB "
            f"({est.matches} matches)",
            "record fewer matches, rounds or demonstrations",
            cfg.max_recording_mb,
            out,
        )
    return est


def refuse_recording(nbytes: int, estimated: str, smaller: str, bound_mb: int, out: Path) -> None:
    """Raise a one-line ValueError, beginning with ``estimated``, when ``nbytes`` exceed
    ``bound_mb`` (when set) or else the free space where ``out`` is written."""
    if bound_mb:
        if nbytes / 1e6 > bound_mb:
            raise ValueError(
                f"{estimated}, over --max-recording-mb {bound_mb}: {smaller}, or raise the bound"
            )
        return
    where = Path(out).absolute()
    while not where.exists() and where != where.parent:
        where = where.parent
    if not where.is_dir() or not os.access(where, os.W_OK):
        return
    usage = shutil.disk_usage(where)
    if usage.total and nbytes > usage.free:
        raise ValueError(
            f"{estimated}, more than the {usage.free / 1e6:,.0f} MB free on {str(where)!r}: "
            "free space, record less or not at all, or set --max-recording-mb"
        )


PROCESS_MIB: dict[str, float] = {
    "driver": 412.0,
    "expert": 550.0,
    "learner": 463.0,
    "evaluator": 150.0,
    "recorder": 125.0,
}
"""Resident memory of each process before it holds data (the interpreter, torch, gymnasium,
Ray's worker), measured per process after the warm-up of the wide run (1,023 matches of the
fast sizes on 2 CPUs: ``python -m harness.bench.soak --rounds 2 --seeds 33``)."""
TRAJECTORY_BYTES = 12_000
"""A trajectory held in memory (float32 states, int64 actions, float64 rewards: about 48
bytes a step, for the heuristic expert's 230 steps or so)."""


@dataclasses.dataclass(frozen=True)
class MemoryEstimate:
    """Resident memory of a tournament's driver and actors on one machine, in MiB."""

    processes: dict[str, int]
    """How many processes of each kind."""
    data_mib: float
    """What the seeds' pools and the matches' data add to the processes' own memory."""
    mib: float


def estimate_memory(cfg: TournamentConfig, cpus: int) -> MemoryEstimate:
    """The peak resident memory of ``cfg`` on ``cpus`` CPUs: every process's own memory plus
    the data it may come to hold. A slot's expert actor keeps the pool of every seed it has
    served (any slot may serve any seed), a learner actor the data of its match, the driver
    every in-flight match's completed rounds."""
    slots = cfg.max_active or cpus
    processes = {"driver": 1, "expert": slots, "learner": slots, "evaluator": cfg.evaluators}
    if cfg.record:
        processes["recorder"] = 1
    sent = cfg.n_demos + cfg.dagger
    pools = slots * len(cfg.seeds) * (cfg.n_pool + cfg.n_trusted)
    matches = 2 * slots * cfg.rounds * sent  # the learners' and the driver's copies
    data = (pools + matches) * TRAJECTORY_BYTES / (1 << 20)
    own = sum(PROCESS_MIB[k] * n for k, n in processes.items())
    return MemoryEstimate(processes, data, own + data)


def _available_mib() -> float | None:
    """This machine's available memory (``MemAvailable``), None where it cannot be read."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_memory_fits(cfg: TournamentConfig, cpus: int) -> MemoryEstimate:
    """Refuse (a one-line ValueError) a run whose estimated memory exceeds
    ``cfg.max_memory_mb`` (when set) or, on a local instance, this machine's available
    memory (a cluster's machines are not this one: only the bound applies there)."""
    est = estimate_memory(cfg, cpus)
    refuse_memory(
        est,
        "this tournament",
        "use fewer seeds, a smaller pool or fewer matches at once (--max-active)",
        cfg.max_memory_mb,
        cfg.address,
    )
    return est


def refuse_memory(
    est: MemoryEstimate, what: str, smaller: str, bound_mb: int, address: str
) -> None:
    """Raise a one-line ValueError when ``est`` exceeds ``bound_mb`` (when set) or, on a local
    instance (no ``address``), this machine's available memory."""
    bound, over = float(bound_mb), "--max-memory-mb"
    if not bound and not address:
        bound, over = _available_mib() or 0.0, "the memory available on this machine"
    if bound and est.mib > bound:
        raise ValueError(
            f"{what} is estimated to need {est.mib:,.0f} MiB of memory "
            f"({sum(est.processes.values())} processes, {est.data_mib:,.0f} MiB of data), "
            f"over {over} ({bound:,.0f} MiB): {smaller}"
        )
