"""Peak memory of the paper-scale sweep, every process included.

    python -m harness.bench.sweep_memory [--seeds 0] [--n-trajectories 1000] [--workers 2]
        [--sigmas 0,0.54] [--json]

Runs ``lfd-arena sweep --n-trajectories 1000`` (Table 1's scale: 6 sigmas, the 4 learner
variants, the cost attacks, 100 evaluation episodes per point) on a fresh local Ray
instance in this process, with the RSS of the driver and of every Ray process (GCS,
raylet, workers) sampled every 0.5 s, and prints the peak of their sum, what each kind of
process held at that moment, each kind's own peak, and the peak against the memory
estimated before the run (:func:`harness.sweep.limits.estimate_sweep_memory`). Nothing is
written outside a temporary directory.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path
from typing import cast

from harness.cli.loopback import loopback_only

loopback_only()  # before ray is imported: the local instance listens on 127.0.0.1

from harness.distributed.monitor import MemoryMonitor  # noqa: E402
from harness.sweep.limits import estimate_sweep_memory  # noqa: E402
from harness.sweep.run import SweepConfig, run_sweep  # noqa: E402

GIB = 1 << 30
MIB = 1 << 20


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(x) for x in text.replace(",", " ").split())


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.replace(",", " ").split())


def main() -> int:
    ap = argparse.ArgumentParser(description=cast(str, __doc__).splitlines()[0])
    ap.add_argument(
        "--seeds", type=_ints, default=(0, 1, 2), help="seeds (default 0,1,2: the full sweep)"
    )
    ap.add_argument("--n-trajectories", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--sigmas", type=_floats, default=None, help="sigmas (default the paper's)")
    ap.add_argument("--interval", type=float, default=0.5, help="seconds between samples")
    ap.add_argument(
        "--json", action="store_true", help="end with one JSON line: the peak and the estimate"
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="lfd-sweep-memory-") as tmp:
        cfg = SweepConfig(
            out=str(Path(tmp) / "sweep"),
            seeds=args.seeds,
            n_trajectories=args.n_trajectories,
            workers=args.workers,
            **({"sigmas": args.sigmas} if args.sigmas else {}),
        )
        estimate = estimate_sweep_memory(cfg)
        t0 = time.perf_counter()
        with MemoryMonitor(args.interval, store=False) as mon:
            doc = run_sweep(cfg, progress=False)
        wall = time.perf_counter() - t0
        mcap = Path(tmp) / "sweep" / "sweep.mcap"
        mcap_mb = mcap.stat().st_size / 1e6 if mcap.exists() else 0.0
    peak = mon.peak()
    assert peak is not None, "no sample taken"
    per_role_peak: dict[str, int] = {}
    per_proc_peak: dict[str, int] = {}
    for s in mon.samples:
        for role, r in s.by_role().items():
            per_role_peak[role] = max(per_role_peak.get(role, 0), r)
        for role, r in s.rss.values():
            per_proc_peak[role] = max(per_proc_peak.get(role, 0), r)
    counts: dict[str, int] = {}
    for role, _ in peak.rss.values():
        counts[role] = counts.get(role, 0) + 1
    print(
        f"sweep: seeds {list(cfg.seeds)}, {cfg.n_trajectories} trajectories per point, "
        f"{len(doc.points)} points, {cfg.workers} learner actors; wall {wall:.0f} s; "
        f"recording {mcap_mb:.1f} MB; {len(mon.samples)} samples every {args.interval} s; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(
        f"peak RSS summed over the process tree: {peak.total() / GIB:.2f} GiB "
        f"({len(peak.rss)} processes) at {peak.t:.0f} s"
    )
    print(
        "| process kind | processes at the peak | RSS at the peak (MiB) | own peak of the kind (MiB) | largest process (MiB) |"
    )
    print("|---|---|---|---|---|")
    at_peak = peak.by_role()
    for role in sorted(per_role_peak, key=lambda r: -per_role_peak[r]):
        print(
            f"| {role} | {counts.get(role, 0)} | {at_peak.get(role, 0) / MIB:.0f} | "
            f"{per_role_peak[role] / MIB:.0f} | {per_proc_peak[role] / MIB:.0f} |"
        )
    tree_mib = peak.total() / MIB
    print(
        f"estimated before the run (harness.sweep.limits): {estimate.mib:,.0f} MiB "
        f"({estimate.data_mib:,.0f} MiB of data); measured peak / estimate "
        f"{tree_mib / estimate.mib:.2f}"
    )
    print("config: " + str({k: v for k, v in dataclasses.asdict(cfg).items() if k != "out"}))
    if args.json:
        print(json.dumps({"peak_mib": tree_mib, "estimate_mib": estimate.mib, "wall": wall}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
