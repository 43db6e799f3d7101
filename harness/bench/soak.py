"""Long runs: a soak tournament of hundreds of rounds with its memory sampled throughout.

    python -m harness.bench.soak [--rounds 6] [--seeds 3] [--num-cpus 2] [--series]

Plays :func:`harness.soak.soak_config` (the fast tournament's sizes with 6 expert x 5
learner strategies: 93 matches x 6 rounds = 558 rounds by default) on a fresh local Ray
instance and prints, for the driver, the actors (by class), the whole process tree and
the object store, the peak in the fifth of the rounds after the warm-up and in the last
fifth, and the growth between them (the slow test ``tests/reliability/test_soak.py``
asserts it stays within 10%). ``--series`` also prints the samples (completed rounds,
MiB). Nothing is written outside a temporary directory.
"""

from __future__ import annotations

import argparse
import os

from harness.cli.loopback import loopback_only

loopback_only()  # before ray is imported: the local instance listens on 127.0.0.1

from harness.soak import run_soak, soak_config  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=6, help="rounds per match (default 6)")
    ap.add_argument("--seeds", type=int, default=3, help="match seeds 0..N-1 (default 3)")
    ap.add_argument("--num-cpus", type=int, default=2)
    ap.add_argument("--interval", type=float, default=1.0, help="seconds between samples")
    ap.add_argument("--series", action="store_true", help="also print every sample")
    args = ap.parse_args()
    cfg = soak_config(rounds=args.rounds, seeds=args.seeds)
    rep = run_soak(cfg, num_cpus=args.num_cpus, interval=args.interval)
    print(
        f"soak: {rep.matches} matches x {cfg.rounds} rounds = {rep.rounds} rounds on "
        f"{args.num_cpus} CPUs in {rep.wall_seconds:.0f} s ({rep.rounds / rep.wall_seconds * 60:.0f} "
        f"rounds/min); {len(rep.samples)} samples; load average {os.getloadavg()[0]:.1f}"
    )
    print(
        "windows: after the warm-up = rounds "
        f"[{0.2 * rep.rounds:.0f}, {0.4 * rep.rounds:.0f}), end = rounds [{0.8 * rep.rounds:.0f}, "
        f"{rep.rounds}]; peak of each window"
    )
    print(rep.table())
    if args.series:
        from harness.soak import _quantities

        mib = 1 << 20
        names = list(rep.window)
        print("| rounds | seconds | " + " | ".join(names) + " |")
        print("|---|---|" + "---|" * len(names))
        for s in rep.samples:
            q = _quantities(s)
            print(
                f"| {s.progress} | {s.t:.0f} | "
                + " | ".join(f"{q[n] / mib:.1f}" if n in q else "" for n in names)
                + " |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
