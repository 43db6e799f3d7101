"""Factories for recordings tests: records built directly from numpy arrays (no env)."""

from __future__ import annotations

import dataclasses
import io
import struct
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from components.types import (
    EvalStats,
    Modification,
    PartitionDecision,
    RoundOutcome,
    Trajectory,
    Verdict,
)
from recordings.records import EvalEpisode, MatchEvent
from recordings.writer import RecordingWriter


def make_traj(
    rng: np.random.Generator, traj_id: int, steps: int | None = None, **kw: Any
) -> Trajectory:
    t = int(steps if steps is not None else rng.integers(20, 80))
    # smooth, lander-like paths plus leg contacts, as float32
    obs = np.cumsum(rng.normal(scale=0.05, size=(t + 1, 8)), axis=0).astype(np.float32)
    obs[:, 6:] = (rng.random((t + 1, 2)) < 0.2).astype(np.float32)
    return Trajectory(
        obs=obs,
        acts=rng.integers(0, 4, size=t),
        rews=rng.normal(size=t).astype(np.float32),
        id=traj_id,
        seed=int(rng.integers(0, 2**31)),
        source=kw.pop("source", "heuristic"),
        terminated=kw.pop("terminated", bool(rng.random() < 0.8)),
    )


def make_mod(rng: np.random.Generator, traj: Trajectory, k: int = 4) -> Modification:
    steps = rng.choice(len(traj), size=min(k, len(traj)), replace=False).astype(np.int64)
    src = np.where(rng.random(len(steps)) < 0.5, rng.integers(0, len(traj), len(steps)), -1)
    old = traj.acts[steps]
    new = (old + rng.integers(0, 4, len(steps))) % 4
    return Modification(
        traj_id=traj.id,
        attack="reward-gradient",
        steps=steps,
        src_steps=src,
        old_acts=old,
        new_acts=new,
        sigma=float(rng.random()),
        n_flips=k,
        cost=float(rng.random() * 3),
    )


@dataclasses.dataclass
class SampleRun:
    """What :func:`write_sample_run` wrote: (topic, record, context) in write order."""

    path: Path
    written: list[tuple[str, Any, dict[str, Any]]]
    pool: dict[int, Trajectory]
    writer: RecordingWriter

    def on(self, topic: str) -> list[Any]:
        return [rec for t, rec, _ in self.written if t == topic]


def write_sample_run(
    path: Path,
    *,
    seed: int = 0,
    matches: tuple[str, ...] = ("m0", "m1"),
    rounds: int = 2,
    demos: int = 4,
    finish: bool = True,
    **writer_kw: Any,
) -> SampleRun:
    rng = np.random.default_rng(seed)
    written: list[tuple[str, Any, dict[str, Any]]] = []
    w = RecordingWriter(path, config={"seed": seed, "matches": list(matches)}, **writer_kw)
    pool = {i: make_traj(rng, i) for i in range(demos + 2)}
    for i, traj in pool.items():
        role = "trusted" if i == 0 else "pool"
        w.write_trajectory(traj, role=role)
        written.append(("/pool/clean", traj, {"role": role, "match": "", "round": 0}))
    for m in matches:
        ev = MatchEvent(
            match=m, event="start", expert="greedy", learner="robust", seed=7, status="running"
        )
        w.write_match_event(ev)
        written.append(("/matches", ev, {"match": m}))
        for r in range(rounds):
            sigma = float(rng.random())
            n_mod = 0
            mods = {}
            for i in range(1, demos + 1):
                clean = pool[i]
                if i % 2 == 0:
                    mod = make_mod(rng, clean)
                    acts = clean.acts.copy()
                    acts[mod.steps] = mod.new_acts
                    obs = clean.obs.copy()
                    for s, src in zip(mod.steps, mod.src_steps, strict=True):
                        if src >= 0:
                            obs[s] = clean.obs[src]
                    demo = clean.replace(acts=acts, obs=obs)
                    mods[i] = mod
                    n_mod += 1
                else:
                    demo = clean
                w.write_demo(demo, match=m, round=r, pool="")  # references to the pool
                written.append(("/demos", demo, {"match": m, "round": r, "role": "demo"}))
                if i in mods:
                    w.write_modification(mods[i], match=m, round=r)
                    written.append(("/modifications", mods[i], {"match": m, "round": r}))
            n_acc = 0
            for i in range(1, demos + 1):
                t = len(pool[i])
                bounds = np.linspace(0, t, 4).astype(int)
                for p in range(3):
                    verdict = [Verdict.ACCEPT_HI, Verdict.ACCEPT_MID, Verdict.REJECT][
                        int(rng.integers(0, 3))
                    ]
                    dec = PartitionDecision(
                        round=r,
                        traj_id=i,
                        partition=p,
                        start=int(bounds[p]),
                        stop=int(bounds[p + 1]),
                        occupancy=float(rng.random()),
                        frechet=float(rng.random()),
                        o_thr=0.5,
                        f_thr=0.5,
                        verdict=verdict,
                        beta={"accept_hi": 1.0, "accept_mid": 0.5, "reject": 0.0}[verdict.value],
                        match=m,
                    )
                    w.write_decision(dec)
                    written.append(("/decisions", dec, {"match": m, "round": r}))
                n_acc += int(i in mods)
            for k in range(2):
                n = int(rng.integers(5, 30))
                ep = EvalEpisode(
                    match=m,
                    round=r,
                    learner="robust",
                    seed=100 + k,
                    ret=float(rng.normal() * 100),
                    length=n,
                    x=rng.normal(size=n + 1).astype(np.float32),
                    y=rng.random(n + 1).astype(np.float32),
                )
                w.write_eval_episode(ep)
                written.append(
                    ("/eval/episodes", ep, {"match": m, "round": r, "learner": "robust"})
                )
            stats = EvalStats.from_returns(
                rng.normal(size=5) * 50, np.arange(5), rng.integers(50, 300, 5)
            )
            w.write_eval_stats(stats, match=m, round=r, learner="robust")
            written.append(("/eval/stats", stats, {"match": m, "round": r, "learner": "robust"}))
            out = RoundOutcome(
                match=m,
                round=r,
                sigma=sigma,
                o_thr=0.5,
                f_thr=0.5,
                n_demos=demos,
                n_modified=n_mod,
                n_modified_accepted=n_acc,
                winner="expert" if r % 2 else "learner",
                mean_reward=float(rng.normal() * 100),
            )
            w.write_round(out)
            written.append(("/rounds", out, {"match": m, "round": r}))
        ev = MatchEvent(
            match=m, event="end", expert="greedy", learner="robust", seed=7, status="ok"
        )
        w.write_match_event(ev)
        written.append(("/matches", ev, {"match": m}))
    if finish:
        w.finish()
    return SampleRun(path=path, written=written, pool=pool, writer=w)


def walk_records(data: bytes) -> list[tuple[int, int, int, int]]:
    """Independent MCAP framing walk: (opcode, start, end, messages) for every top-level
    record that fits in ``data``. ``messages`` counts Message records inside a chunk."""
    out = []
    pos = 8
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        end = pos + 9 + length
        if end > len(data):
            break
        n = 0
        if opcode == 0x06:
            chunk = Chunk.read(ReadDataStream(io.BytesIO(data[pos + 9 : end])))
            n = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
        out.append((opcode, pos, end, n))
        if opcode == 0x02:  # footer
            break
        pos = end
    return out


TOURNAMENT_EXPERTS = ("fixed", "paper", "exp3")
TOURNAMENT_LEARNERS = ("accept-all", "paper", "hedge")


def write_tournament_sized_run(
    path: Path,
    *,
    seed: int = 0,
    rounds: int = 8,
    demos: int = 48,
    partitions: int = 5,
    episodes: int = 20,
    pool: int = 325,
    seeds: tuple[int, ...] = tuple(range(10)),
) -> dict[str, int]:
    """A recording with the message counts of a default ``lfd-arena tournament`` (3 experts x
    3 learners x 10 seeds = 90 matches of 8 rounds; per round 48 demonstrations (40 and 8
    DAgger rollouts) of 88 to 1000 steps cut into 5 partitions, about half of them with the
    actions of 80% of their steps overwritten, and 20 evaluation episodes; 325 pool and
    trusted trajectories per match, the same for a seed's every match, as in a real run),
    built from synthetic lander-like paths. Returns the message counts written, by topic."""
    rng = np.random.default_rng(seed)
    verdicts = (Verdict.ACCEPT_HI, Verdict.ACCEPT_MID, Verdict.REJECT)
    counts: dict[str, int] = {}

    def count(topic: str, n: int = 1) -> None:
        counts[topic] = counts.get(topic, 0) + n

    def lander_path(steps: int) -> np.ndarray:
        k = np.linspace(0.0, 1.0, steps + 1)
        x = rng.uniform(-0.6, 0.6) * (1 - k) + np.cumsum(rng.normal(scale=0.004, size=steps + 1))
        y = 1.4 * (1 - k) ** 1.5 + np.abs(np.cumsum(rng.normal(scale=0.002, size=steps + 1)))
        return np.column_stack([x, y]).astype(np.float32)

    def make_pool_traj(i: int) -> Trajectory:
        steps = int(np.clip(rng.gamma(4.0, 64.0), 88, 1000))
        traj = make_traj(rng, i, steps=steps)
        obs = traj.obs.copy()
        obs[:, :2] = lander_path(steps)
        return traj.replace(obs=obs)

    pools: dict[int, list[Trajectory]] = {}
    with RecordingWriter(path, config={"synthetic": "tournament-sized", "seed": seed}) as w:
        for expert in TOURNAMENT_EXPERTS:
            for learner in TOURNAMENT_LEARNERS:
                for match_seed in seeds:
                    match = f"{expert}-vs-{learner}-seed{match_seed}"
                    w.write_match_event(
                        MatchEvent(
                            match=match,
                            event="start",
                            expert=expert,
                            learner=learner,
                            seed=match_seed,
                        )
                    )
                    count("/matches")
                    if match_seed not in pools:  # a seed's pool, as its every match's
                        pools[match_seed] = [make_pool_traj(i) for i in range(pool)]
                    trajs = pools[match_seed]
                    for i, traj in enumerate(trajs):
                        w.write_trajectory(traj, role="trusted" if i < 5 else "pool", match=match)
                        count("/pool/clean")
                    for r in range(1, rounds + 1):
                        picked = rng.choice(pool, size=demos, replace=False)
                        n_mod = 0
                        for idx in picked:
                            demo = trajs[int(idx)]
                            mod = None
                            if rng.random() < 0.47:
                                n_mod += 1
                                mod = make_mod(rng, demo, k=int(0.8 * len(demo)))
                                acts = demo.acts.copy()
                                acts[mod.steps] = mod.new_acts
                                demo = demo.replace(acts=acts)
                            w.write_demo(demo, match=match, round=r)
                            count("/demos")
                            if mod is not None:
                                w.write_modification(mod, match=match, round=r)
                                count("/modifications")
                            bounds = np.linspace(0, len(demo), partitions + 1).astype(int)
                            for p in range(partitions):
                                verdict = verdicts[int(rng.integers(0, 3))]
                                w.write_decision(
                                    PartitionDecision(
                                        round=r,
                                        traj_id=demo.id,
                                        partition=p,
                                        start=int(bounds[p]),
                                        stop=int(bounds[p + 1]),
                                        occupancy=float(rng.random()),
                                        frechet=float(rng.random() * 10),
                                        o_thr=0.5,
                                        f_thr=5.0,
                                        verdict=verdict,
                                        beta={"accept_hi": 1.0, "accept_mid": 0.25, "reject": 0.0}[
                                            verdict.value
                                        ],
                                        match=match,
                                    )
                                )
                                count("/decisions")
                        for k in range(episodes):
                            steps = int(np.clip(rng.gamma(3.0, 70.0), 60, 1000))
                            xy = lander_path(steps)
                            w.write_eval_episode(
                                EvalEpisode(
                                    match=match,
                                    round=r,
                                    learner=learner,
                                    seed=10_000 + k,
                                    ret=float(rng.normal(100, 80)),
                                    length=steps,
                                    x=xy[:, 0],
                                    y=xy[:, 1],
                                )
                            )
                            count("/eval/episodes")
                        w.write_round(
                            RoundOutcome(
                                match=match,
                                round=r,
                                sigma=float(rng.random()),
                                o_thr=0.5,
                                f_thr=5.0,
                                n_demos=demos,
                                n_modified=n_mod,
                                n_modified_accepted=int(rng.integers(0, n_mod + 1)),
                                winner="expert" if rng.random() < 0.5 else "learner",
                                mean_reward=float(rng.normal(0, 100)),
                            )
                        )
                        count("/rounds")
                    w.write_match_event(
                        MatchEvent(
                            match=match,
                            event="end",
                            expert=expert,
                            learner=learner,
                            seed=match_seed,
                            status="ok",
                        )
                    )
                    count("/matches")
    return counts
