"""Long runs: a soak tournament of hundreds of rounds with its memory sampled throughout.

    python -m harness.bench.soak [--rounds 6] [--seeds 3] [--num-cpus 2] [--series] [--out DIR]

Plays :func:`harness.soak.soak_config` (the fast tournament's sizes with 6 expert x 5
learner strategies: 93 matches x 6 rounds = 558 rounds by default) on a fresh local Ray
instance and prints, for the driver, the actors (by class), the whole process tree and
the object store, the peak in the fifth of the rounds after the warm-up and in the last
fifth, and the growth between them (the slow test ``tests/reliability/test_soak.py``
asserts it stays within 10%). ``--series`` also prints the samples (completed rounds,
MiB). Nothing is written outside a temporary directory, unless ``--out DIR`` keeps the
run there; the recording is then read back whole (every round and match counted against
the configuration) and its size printed.

The wide run of the README's fault table: ``--rounds 2 --seeds 33`` (6 x 5 x 33 matches and
33 references: 1,023 matches, 2,046 rounds).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import cast

from harness.cli.loopback import loopback_only

loopback_only()  # before ray is imported: the local instance listens on 127.0.0.1

from harness.soak import run_soak, sample_quantities, soak_config  # noqa: E402


def _read_back(path: Path, matches: int, rounds: int) -> str:
    """Every message of the recording read and decoded; its rounds and matches counted."""
    from recordings.reader import open_recording

    t0 = time.perf_counter()
    with open_recording(path) as rec:
        n = sum(1 for _ in rec.entries())
        done = sum(1 for _ in rec.rounds())
        summary = rec.summary()
    if done != matches * rounds or len(summary.matches) != matches:
        raise SystemExit(
            f"the recording holds {done} rounds of {len(summary.matches)} matches, "
            f"expected {matches * rounds} of {matches}"
        )
    return (
        f"recording: {path.stat().st_size / 1e6:.1f} MB, {n} messages read back in "
        f"{time.perf_counter() - t0:.0f} s: {done} rounds of {len(summary.matches)} matches, "
        "as played"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=cast(str, __doc__).splitlines()[0])
    ap.add_argument("--rounds", type=int, default=6, help="rounds per match (default 6)")
    ap.add_argument("--seeds", type=int, default=3, help="match seeds 0..N-1 (default 3)")
    ap.add_argument("--num-cpus", type=int, default=2)
    ap.add_argument("--interval", type=float, default=1.0, help="seconds between samples")
    ap.add_argument("--series", action="store_true", help="also print every sample")
    ap.add_argument("--out", default=None, help="keep the run (and its recording) in DIR")
    args = ap.parse_args()
    cfg = soak_config(rounds=args.rounds, seeds=args.seeds)
    out = None if args.out is None else Path(args.out)
    rep = run_soak(cfg, num_cpus=args.num_cpus, interval=args.interval, out_dir=out)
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
    if out is not None:
        print(_read_back(out / "tournament.mcap", rep.matches, cfg.rounds))
    if args.series:
        mib = 1 << 20
        names = list(rep.window)
        print("| rounds | seconds | " + " | ".join(names) + " |")
        print("|---|---|" + "---|" * len(names))
        for s in rep.samples:
            q = sample_quantities(s)
            print(
                f"| {s.progress} | {s.t:.0f} | "
                + " | ".join(f"{q[n] / mib:.1f}" if n in q else "" for n in names)
                + " |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
