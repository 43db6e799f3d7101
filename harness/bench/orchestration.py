"""The orchestration ceiling of one driver and one recorder: how many rounds per second they
can schedule, referee and record, and the cluster size at which each becomes the bottleneck.

    python -m harness.bench.orchestration [--seeds 8] [--rounds 6] [--record-rounds 200]

1. Driver: a tournament whose rounds are tiny (2 demonstrations, 1 evaluation episode, a
   few gradient steps) on a fresh local 2-CPU instance, recorded; the driver's CPU time per
   round (this process's: it schedules every task, referees every round and forwards the
   records) is the ceiling ``1 / (driver CPU-seconds per round)`` rounds per second.
2. Recorder: the recorder actor alone on the same kind of instance, fed ``--record-rounds``
   rounds of the default tournament's payload (its demonstrations per round, the
   modifications of sigma 0.54, N decisions per demonstration, its evaluation episodes),
   each already in the object store as the actors would leave it; messages, bytes and rounds
   per second of the actor's own CPU time and of the wall clock.
3. The default tournament's CPU-seconds per round (``--round-cpu-seconds``: measured by
   ``lfd-arena tournament``, cores x wall / rounds) divided by each ceiling's seconds per
   round gives the CPUs at which that part would be saturated.

Nothing is written outside a temporary directory.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any, cast

import numpy as np

from harness.cli.loopback import loopback_only

loopback_only()  # before ray is imported: the local instance listens on 127.0.0.1

import ray  # noqa: E402

from components.actor_records import LearnerRound  # noqa: E402
from components.attacks import CostScale, make_attack  # noqa: E402
from components.experts import HeuristicExpert, generate_trajectories  # noqa: E402
from components.types import (  # noqa: E402
    EvalEpisode,
    PartitionDecision,
    RoundOutcome,
    Verdict,
    partition_bounds,
)
from harness.bench.pinned import init_local  # noqa: E402
from harness.distributed.recorder import RecorderActor  # noqa: E402
from harness.tournament.config import TournamentConfig  # noqa: E402
from harness.tournament.run import run_tournament  # noqa: E402

__all__ = ["driver_ceiling", "main", "recorder_ceiling"]


def tiny_config(seeds: int, rounds: int, out: str) -> TournamentConfig:
    """The fast tournament with rounds as small as the harness allows."""
    return TournamentConfig.fast(
        expert_strategies=("fixed", "paper"),
        learner_strategies=("accept-all", "fixed", "paper"),
        seeds=tuple(range(seeds)),
        rounds=rounds,
        n_pool=8,
        n_demos=2,
        n_trusted=2,
        n_eval=1,
        n_final_eval=1,
        epochs=1,
        min_updates=2,
        warm_updates=1,
        record=True,
        replay=False,
        out=out,
    )


def driver_ceiling(seeds: int, rounds: int, num_cpus: int = 2) -> dict[str, Any]:
    """A tiny-round tournament; the driver's CPU time and the wall time per round."""
    with tempfile.TemporaryDirectory(prefix="lfd-orch-") as tmp:
        cfg = tiny_config(seeds, rounds, tmp)
        init_local(num_cpus)
        try:
            cpu0, wall0 = time.process_time(), time.perf_counter()
            res = run_tournament(cfg, progress=False, out_dir=Path(tmp) / "run")
            cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
            messages = res.run.recorded_messages if res.run else 0
        finally:
            ray.shutdown()
    n_rounds = sum(len(m.rounds) for m in res.matches)
    return {
        "matches": len(res.matches),
        "rounds": n_rounds,
        "wall_seconds": wall,
        "driver_cpu_seconds": cpu,
        "driver_cpu_per_round": cpu / n_rounds,
        "rounds_per_second": n_rounds / wall,
        "ceiling_rounds_per_second": n_rounds / cpu,
        "recorded_messages": messages,
    }


def default_round_payload(cfg: TournamentConfig, sigma: float = 0.54) -> tuple:
    """One round of the default tournament as the recorder receives it: demonstrations
    (``sigma`` of them modified by the run's attack), modifications, the learner's result with
    N decisions per demonstration, and the round's evaluation episodes."""
    expert = HeuristicExpert()
    demos = generate_trajectories(expert, range(cfg.n_demos))
    attack = make_attack(
        "action-noise", expert=expert, scale=CostScale.fit(demos), flip_frac=cfg.flip_frac
    )
    demos, mods = attack.apply(demos, sigma, np.random.default_rng(0))
    decisions = []
    for t in demos:
        b = partition_bounds(len(t), cfg.n_partitions)
        for i in range(cfg.n_partitions):
            decisions.append(
                PartitionDecision(
                    round=0,
                    traj_id=t.id,
                    partition=i,
                    start=b[i],
                    stop=b[i + 1],
                    occupancy=0.1,
                    frechet=5.0,
                    o_thr=0.2,
                    f_thr=7.0,
                    verdict=Verdict.ACCEPT_HI,
                    beta=1.0,
                    match="m",
                )
            )
    result = LearnerRound(
        decisions=tuple(decisions),
        o_thr=0.2,
        f_thr=7.0,
        demo_thr=float("inf"),
        accepted_fraction=1.0,
        kept_earlier=0,
        dropped_earlier=0,
    )
    evals = generate_trajectories(expert, range(900_000, 900_000 + cfg.n_eval))
    episodes = [
        EvalEpisode(
            match="m",
            round=0,
            learner="paper",
            seed=t.seed,
            ret=t.ret,
            length=len(t),
            x=t.obs[:, 0],
            y=t.obs[:, 1],
        )
        for t in evals
    ]
    return demos, mods, result, episodes


def recorder_ceiling(n_rounds: int, num_cpus: int = 2) -> dict[str, Any]:
    """The recorder actor fed ``n_rounds`` rounds of the default tournament's payload."""
    cfg = TournamentConfig()
    demos, mods, result, episodes = default_round_payload(cfg)
    with tempfile.TemporaryDirectory(prefix="lfd-orch-") as tmp:
        path = os.path.join(tmp, "rec.mcap")
        init_local(num_cpus)
        try:
            rec: Any = RecorderActor.remote(path, {"bench": "orchestration"})  # Ray handle
            pid: int = ray.get(rec.__ray_call__.remote(lambda self: os.getpid()))
            refs = [ray.put(demos), ray.put(mods), ray.put(result), ray.put(episodes)]

            def cpu() -> float:
                import psutil

                t = psutil.Process(pid).cpu_times()
                return t.user + t.system

            cpu0, wall0 = cpu(), time.perf_counter()
            acks = []
            for r in range(n_rounds):
                outcome = RoundOutcome(
                    match=f"m{r % 30}",
                    round=r // 30,
                    sigma=0.54,
                    o_thr=0.2,
                    f_thr=7.0,
                    n_demos=len(demos),
                    n_modified=len(mods),
                    n_modified_accepted=0,
                    winner="learner",
                    mean_reward=200.0,
                )
                acks.append(rec.round.remote(outcome, *refs))
            ray.get(acks)
            messages: int = ray.get(rec.finish.remote())
            wall, used = time.perf_counter() - wall0, cpu() - cpu0
            size = Path(path).stat().st_size
        finally:
            ray.shutdown()
    per_round = 1 + len(demos) + len(mods) + len(result.decisions) + len(episodes)
    return {
        "rounds": n_rounds,
        "messages_per_round": per_round,
        "messages": messages,
        "bytes": size,
        "wall_seconds": wall,
        "recorder_cpu_seconds": used,
        "rounds_per_second": n_rounds / wall,
        "messages_per_second": messages / wall,
        "mib_per_second": size / wall / (1 << 20),
        "ceiling_rounds_per_second": n_rounds / max(used, 1e-9),
        "demos_per_round": len(demos),
        "decisions_per_round": len(result.decisions),
        "episodes_per_round": len(episodes),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=cast(str, __doc__).splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="match seeds of the tiny tournament")
    ap.add_argument("--rounds", type=int, default=6, help="rounds per match of the tiny tournament")
    ap.add_argument("--record-rounds", type=int, default=200, help="rounds fed to the recorder")
    ap.add_argument(
        "--round-cpu-seconds",
        type=float,
        default=0.0,
        help="CPU-seconds per round of the default tournament (cores x wall / rounds); "
        "0: skip the cluster-size estimate",
    )
    args = ap.parse_args()
    d = driver_ceiling(args.seeds, args.rounds)
    print(
        f"driver: {d['matches']} matches, {d['rounds']} tiny rounds in {d['wall_seconds']:.1f} s "
        f"({d['rounds_per_second']:.1f} rounds/s on 2 CPUs); driver CPU {d['driver_cpu_seconds']:.1f} s "
        f"= {d['driver_cpu_per_round'] * 1e3:.1f} ms per round -> ceiling "
        f"{d['ceiling_rounds_per_second']:.0f} rounds/s; load average {os.getloadavg()[0]:.1f}"
    )
    r = recorder_ceiling(args.record_rounds)
    print(
        f"recorder: {r['rounds']} default-size rounds ({r['demos_per_round']} demos, "
        f"{r['decisions_per_round']} decisions, {r['episodes_per_round']} episodes: "
        f"{r['messages_per_round']} messages each) in {r['wall_seconds']:.1f} s: "
        f"{r['rounds_per_second']:.1f} rounds/s, {r['messages_per_second']:.0f} messages/s, "
        f"{r['mib_per_second']:.1f} MiB/s; recorder CPU {r['recorder_cpu_seconds']:.1f} s -> ceiling "
        f"{r['ceiling_rounds_per_second']:.1f} rounds/s; {r['bytes'] / r['rounds'] / 1024:.0f} KiB per round"
    )
    if args.round_cpu_seconds > 0:
        for name, ceiling in (
            ("driver", d["ceiling_rounds_per_second"]),
            ("recorder", r["ceiling_rounds_per_second"]),
        ):
            print(
                f"{name} saturates at about {args.round_cpu_seconds * ceiling:.0f} CPUs "
                f"({args.round_cpu_seconds:.2f} CPU-s per default round x {ceiling:.1f} rounds/s)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
