"""Size and speed of recordings: bytes per trajectory step, write/read throughput.

Run::

    python -m harness.bench.recording_size           # real LunarLander episodes if gymnasium is installed
    python -m harness.bench.recording_size --synthetic

Trajectories come from gymnasium's heuristic LunarLander controller (real physics, so
realistic compressibility); with ``--synthetic`` (or without gymnasium) from smooth random
walks. Figures are printed; nothing is written outside a temporary directory.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import cast

import numpy as np

from components.types import PartitionDecision, Trajectory, Verdict
from recordings import RecordingWriter, open_recording


def lander_trajectories(n: int, seed: int = 0) -> list[Trajectory]:
    import gymnasium as gym
    from gymnasium.envs.box2d.lunar_lander import heuristic

    env = gym.make("LunarLander-v3")
    out = []
    for i in range(n):
        o, _ = env.reset(seed=seed + i)
        obs, acts, rews = [o], [], []
        while True:
            a = heuristic(env.unwrapped, o)
            o, r, term, trunc, _ = env.step(a)
            obs.append(o)
            acts.append(a)
            rews.append(r)
            if term or trunc:
                break
        out.append(Trajectory(obs=np.asarray(obs), acts=np.asarray(acts), rews=np.asarray(rews),
                              id=i, seed=seed + i, source="heuristic",
                              terminated=bool(term)))  # fmt: skip
    env.close()
    return out


def synthetic_trajectories(n: int, seed: int = 0) -> list[Trajectory]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        t = int(rng.integers(150, 450))
        obs = np.cumsum(rng.normal(scale=0.02, size=(t + 1, 8)), axis=0).astype(np.float32)
        obs[:, 6:] = 0.0
        obs[-20:, 6:] = 1.0
        out.append(Trajectory(obs=obs, acts=rng.integers(0, 4, t),
                              rews=rng.normal(size=t).astype(np.float32), id=i, seed=i,
                              source="synthetic"))  # fmt: skip
    return out


def decisions(n: int) -> list[PartitionDecision]:
    rng = np.random.default_rng(1)
    verdicts = list(Verdict)
    return [
        PartitionDecision(round=i // 100, traj_id=i // 10, partition=i % 10, start=(i % 10) * 30,
                          stop=(i % 10) * 30 + 30, occupancy=float(rng.random()),
                          frechet=float(rng.random()), o_thr=0.4, f_thr=0.6,
                          verdict=verdicts[i % 3], beta=[1.0, 0.5, 0.0][i % 3], match="m0")
        for i in range(n)
    ]  # fmt: skip


def write_demos(path: Path, trajs: list[Trajectory], repeat: int, **kw: object) -> float:
    t0 = time.perf_counter()
    with RecordingWriter(path, **kw) as w:  # type: ignore[arg-type]
        for r in range(repeat):
            for traj in trajs:
                w.write_demo(traj, match="m0", round=r)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=cast(str, __doc__).splitlines()[0])
    ap.add_argument("--episodes", type=int, default=60)
    ap.add_argument("--synthetic", action="store_true")
    args = ap.parse_args()
    source = "synthetic"
    if not args.synthetic:
        try:
            trajs = lander_trajectories(args.episodes)
            source = "LunarLander-v3 heuristic"
        except ImportError:
            trajs = synthetic_trajectories(args.episodes)
    else:
        trajs = synthetic_trajectories(args.episodes)
    steps = sum(len(t) for t in trajs)
    raw = sum(t.obs.nbytes + len(t) + t.rews.nbytes for t in trajs)  # f32 obs+rews, u8 acts
    print(f"trajectories: {len(trajs)} from {source}, {steps} steps "
          f"(mean {steps / len(trajs):.0f} per episode), raw arrays {raw / steps:.1f} B/step")  # fmt: skip
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        print(
            "\n/demos, one copy of each trajectory (different rounds: no duplicates within a chunk):"
        )
        print(f"  {'flush policy':<34} {'bytes/step':>10} {'per 300 steps':>14} {'msgs/s':>9}")
        for label, kw in [
            ("default (256 msgs / 5 s, 1 MiB)", {}),
            ("every 16 messages", {"flush_every_messages": 16}),
            ("every message (worst case)", {"flush_every_messages": 1}),
        ]:
            p = tmp / "demos.mcap"
            # distinct trajectories only: repeat=1, so zstd cannot exploit exact copies
            dt = write_demos(p, trajs, 1, **kw)
            size = os.path.getsize(p)
            print(f"  {label:<34} {size / steps:>10.1f} {300 * size / steps / 1024:>11.2f} KB "
                  f"{len(trajs) / dt:>9.0f}")  # fmt: skip
        p = tmp / "tp.mcap"
        repeat = 10
        dt = write_demos(p, trajs, repeat)
        n = repeat * len(trajs)
        print(f"\nwrite throughput, trajectories: {n / dt:,.0f} msgs/s "
              f"({n * steps / len(trajs) / dt:,.0f} steps/s; default flush policy)")  # fmt: skip
        decs = decisions(20000)
        p = tmp / "dec.mcap"
        t0 = time.perf_counter()
        with RecordingWriter(p) as w:
            for dec in decs:
                w.write_decision(dec)
        dt = time.perf_counter() - t0
        print(f"write throughput, decisions:    {len(decs) / dt:,.0f} msgs/s "
              f"({os.path.getsize(p) / len(decs):.1f} B/decision on disk)")  # fmt: skip
        t0 = time.perf_counter()
        with open_recording(tmp / "tp.mcap") as rec:
            got = sum(1 for _ in rec.demos())
        dt = time.perf_counter() - t0
        print(f"read throughput, trajectories:  {got / dt:,.0f} msgs/s (open + check + decode)")
        t0 = time.perf_counter()
        with open_recording(p) as rec:
            got = sum(1 for _ in rec.decisions())
        dt = time.perf_counter() - t0
        print(f"read throughput, decisions:     {got / dt:,.0f} msgs/s (open + check + decode)")


if __name__ == "__main__":
    main()
