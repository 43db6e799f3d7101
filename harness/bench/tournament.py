"""Tournament rows: 5 (throughput on 2 CPUs vs 1), 6 (recording on vs off) and 7 (peak
memory of the driver and every Ray process)."""

from __future__ import annotations

import dataclasses
from typing import Any

from harness.bench.context import Context
from harness.bench.rows import Check, make_row
from harness.bench.sizes import GIB
from harness.tournament.config import TournamentConfig

__all__ = ["row_current_default", "row_memory", "row_recording", "row_tournament_cpus"]


def _preset(ctx: Context):
    """The config constructor rows 5 and 6 start from: the default or the fast preset."""
    return TournamentConfig.fast if ctx.sizes.tournament_fast else TournamentConfig


def _small_tournament(ctx: Context, record: bool):
    """The tournament of rows 5 and 6 (the earlier default one, or the fast preset)."""
    return _preset(ctx)(**{**ctx.sizes.tournament, "replay": False, "record": record})


def _config_diff(cfg: TournamentConfig, base: TournamentConfig) -> dict[str, Any]:
    ref = base.to_dict()
    return {k: v for k, v in cfg.to_dict().items() if v != ref.get(k)}


def _cpu_seconds_per_round(run: dict[str, Any]) -> float:
    """Core-seconds of wall time per round: wall seconds x CPUs / rounds (what a round costs
    the machine, idle cores included)."""
    return run["wall_seconds"] * run["num_cpus"] / max(1, run["rounds"])


def row_tournament_cpus(ctx: Context) -> dict[str, Any]:
    cfg = _small_tournament(ctx, record=False)
    ones, twos = [], []
    for k in range(max(1, ctx.sizes.throughput_runs)):  # alternated: 1, 2, 1, 2, ...
        ones.append(ctx.tournament(cfg, 1, repeat=k))
        twos.append(ctx.tournament(cfg, 2, repeat=k))
    one = min(ones, key=lambda r: r["wall_seconds"])
    two = min(twos, key=lambda r: r["wall_seconds"])
    m, b = two["rounds_per_minute"], one["rounds_per_minute"]
    label = "fast config" if ctx.sizes.tournament_fast else "the earlier default tournament"
    per_round = _cpu_seconds_per_round(two)
    walls = "; ".join(
        f"run {k + 1}: 1 CPU {x['wall_seconds']:.1f} s, 2 CPUs {y['wall_seconds']:.1f} s"
        for k, (x, y) in enumerate(zip(ones, twos, strict=True))
    )
    return make_row(
        "5",
        what=f"tournament throughput ({label}: {two['matches']} matches x {cfg.rounds} rounds), "
        "2 CPUs vs 1 CPU",
        measured=m,
        baseline=b,
        unit="rounds/min",
        measured_label="local Ray instance, num_cpus=2",
        baseline_label="local Ray instance, num_cpus=1",
        checks=[
            Check("ratio", m / b, ">=", 1.7),
            Check("CPU-s per round (2 CPUs)", per_round, "<=", 0.8),
        ],
        timed=(
            "rounds / wall minutes of run_tournament (from after ray.init to the end of the "
            "matches: actor start-up, every round, the final evaluations, actor teardown); "
            "ray.init / shutdown around each run are excluded (reported in details); "
            f"the best of {len(twos)} run(s) on each CPU count, 1 and 2 CPUs alternated; "
            "CPU-s per round = wall seconds x 2 / rounds of the best 2-CPU run"
        ),
        details={
            "config": _config_diff(cfg, _preset(ctx)()),
            "one_cpu": one,
            "two_cpus": two,
            "walls_one_cpu": [r["wall_seconds"] for r in ones],
            "walls_two_cpus": [r["wall_seconds"] for r in twos],
            "cpu_seconds_per_round": {
                "one_cpu": _cpu_seconds_per_round(one),
                "two_cpus": per_round,
                "every_two_cpu_run": [_cpu_seconds_per_round(r) for r in twos],
            },
        },
        notes=[
            f"a round costs {per_round:.2f} CPU-s on 2 CPUs, {_cpu_seconds_per_round(one):.2f} "
            "on 1 CPU (best runs); every 2-CPU run: "
            + ", ".join(f"{_cpu_seconds_per_round(r):.2f}" for r in twos),
            walls,
            f"each instance confined to its cores by CPU affinity: 1 CPU on {one['cores']}, "
            f"2 CPUs on {two['cores']} (ExpertActor and EvaluatorActor take 0 Ray CPUs and "
            "would otherwise use the second core in the 1-CPU run)",
            f"load average (1 min) during the best runs: 1 CPU {one['loadavg']}, "
            f"2 CPUs {two['loadavg']}",
        ],
    )


def row_recording(ctx: Context) -> dict[str, Any]:
    off_cfg = _small_tournament(ctx, record=False)
    on_cfg = _small_tournament(ctx, record=True)
    offs, ons = [], []
    for k in range(max(1, ctx.sizes.recording_pairs)):  # alternated: off, on, off, on, ...
        offs.append(ctx.tournament(off_cfg, 2, repeat=k))
        ons.append(ctx.tournament(on_cfg, 2, repeat=k))
    on = min(ons, key=lambda r: r["wall_seconds"])
    off = min(offs, key=lambda r: r["wall_seconds"])
    m, b = on["wall_seconds"], off["wall_seconds"]
    walls = "; ".join(
        f"pair {k + 1}: off {x['wall_seconds']:.1f} s, on {y['wall_seconds']:.1f} s"
        for k, (x, y) in enumerate(zip(offs, ons, strict=True))
    )
    return make_row(
        "6",
        what="tournament with the full MCAP recording on vs off",
        measured=m,
        baseline=b,
        unit="s",
        measured_label="record=True (every trajectory, modification, decision, episode)",
        baseline_label="record=False, same tournament",
        checks=[Check("ratio", m / b, "<=", 1.1)],
        timed=(
            "run_tournament wall seconds (after ray.init, incl. the recorder's final flush) "
            f"on a 2-CPU local Ray instance, the best of {len(ons)} run(s) each, record off "
            "and on alternated; the Rerun .rrd replay is off in both"
        ),
        details={
            "record_on": on,
            "record_off": off,
            "walls_on": [r["wall_seconds"] for r in ons],
            "walls_off": [r["wall_seconds"] for r in offs],
            "mcap_bytes": on["mcap_bytes"],
            "recorded_messages": on["recorded_messages"],
        },
        notes=[
            f"{on['recorded_messages']} messages, {on['mcap_bytes'] / 1e6:.2f} MB of MCAP",
            walls,
            *_shared_with_row_5(ctx, off_cfg, len(offs)),
        ],
    )


def _shared_with_row_5(ctx: Context, cfg: TournamentConfig, runs: int) -> list[str]:
    """Row 6's note on which of its record-off runs were row 5's 2-CPU runs."""
    shared = [k + 1 for k in range(runs) if ctx.was_reused(cfg, 2, repeat=k)]
    if not shared:
        return []
    which = ", ".join(str(k) for k in shared)
    return [f"record-off run(s) {which} are row 5's 2-CPU run(s) of the same number"]


def row_memory(ctx: Context, full: bool = False) -> dict[str, Any]:
    s = ctx.sizes
    if s.memory_default or full:
        cfg = TournamentConfig(replay=False)
        label = "default tournament config"
        if not full and s.memory_matches:
            matches = [
                (e, learner) for e in cfg.expert_strategies for learner in cfg.learner_strategies
            ]
            keep = matches[: s.memory_matches]
            cfg = dataclasses.replace(
                cfg,
                seeds=cfg.seeds[:1],
                expert_strategies=tuple(dict.fromkeys(e for e, _ in keep)),
                learner_strategies=tuple(dict.fromkeys(lr for _, lr in keep)),
            )
            label = (
                f"default tournament config, {len(cfg.expert_strategies) * len(cfg.learner_strategies)}"
                f" of its {len(matches) * len(TournamentConfig().seeds)} matches"
            )
    else:
        cfg = _small_tournament(ctx, record=True)
        label = "the row-6 tournament (fast config, recording on)"
    run = ctx.tournament(cfg, 2, memory=True)
    peak, idle = run["peak_rss_bytes"] / GIB, run["idle_rss_bytes"] / GIB
    notes = [
        f"{run['processes_at_peak']} processes at the peak; {run['samples']} samples; "
        f"peak of the PSS sum (shared pages split between processes) "
        f"{run['peak_pss_bytes'] / GIB:.2f} GiB"
    ]
    if s.memory_default and not full and s.memory_matches:
        notes.append(
            "only some matches of the default tournament are run (--full-memory runs all "
            "of them): at most one match per CPU is in flight (one expert and one "
            "learner actor per slot), so the peak is set by the matches in flight, not "
            "by their number"
        )
    if not (s.memory_default or full):
        notes.append(
            "fast mode: the fast config, not the default tournament (row 6's tournament, "
            "recording on, run again with the memory sampled)"
        )
    return make_row(
        "7",
        what=f"peak memory ({label}), driver + every Ray process",
        measured=peak,
        baseline=idle,
        unit="GiB",
        measured_label="peak of the RSS sum over the driver's process tree during run_tournament",
        baseline_label=f"idle local Ray instance (median over {s.idle_seconds:g} s before the run)",
        checks=[Check("peak GiB", peak, "<=", 4)],
        timed=(
            "psutil RSS of this process and all its descendants (GCS, raylet, workers, "
            "agents), summed, sampled every 0.5 s in a thread; shared pages count once per "
            "process, so the sum is an upper bound"
        ),
        details={"run": run, "replay": False},
        notes=notes,
    )


def row_current_default(ctx: Context) -> dict[str, Any]:
    """Row 10: the round rate at today's default tournament (of its first seed in the default
    sizes), beside the earlier default tournament of row 5 on the same 2 CPUs."""
    cfg = TournamentConfig(**{**ctx.sizes.current_default, "record": False, "replay": False})
    now = ctx.tournament(cfg, 2)
    earlier_cfg = _small_tournament(ctx, record=False)
    earlier = ctx.tournament(earlier_cfg, 2)
    m, b = now["rounds_per_minute"], earlier["rounds_per_minute"]
    per_round = _cpu_seconds_per_round(now)
    return make_row(
        "10",
        what=(
            f"tournament round rate at the default config ({now['matches']} matches x "
            f"{cfg.rounds} rounds, DAgger {cfg.dagger}, {cfg.n_final_eval} final episodes, "
            "references) vs the earlier default tournament, 2 CPUs"
        ),
        measured=m,
        baseline=b,
        unit="rounds/min",
        measured_label=f"default TournamentConfig, seeds {list(cfg.seeds)}, num_cpus=2",
        baseline_label="row 5's first 2-CPU run (the earlier default tournament)",
        checks=[],
        timed=(
            "rounds / wall minutes of run_tournament after ray.init, as in row 5 (the "
            "reference matches count their rounds too)"
        ),
        details={
            "config": _config_diff(cfg, TournamentConfig()),
            "run": now,
            "cpu_seconds_per_round": per_round,
        },
        notes=[
            f"a round costs {per_round:.2f} CPU-s at the default config, "
            f"{_cpu_seconds_per_round(earlier):.2f} in the earlier default tournament; "
            "no target: the default config grew (8 rounds, DAgger rollouts, re-decided "
            "memory, references, a final evaluation) for the game's signal"
        ]
        + (
            ["the earlier default tournament is row 5's first 2-CPU run"]
            if ctx.was_reused(earlier_cfg, 2)
            else []
        ),
    )
