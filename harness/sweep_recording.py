"""The sweep's MCAP recording: every point of a sweep written as a one-round match."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from components.referee import referee
from components.types import MatchEvent, RoundOutcome
from recordings import atomic_path
from recordings.writer import RecordingWriter

__all__ = ["point_match_id", "record_sweep"]


def point_match_id(seed: int, attack: str, sigma: float) -> str:
    """The sweep records each (seed, attack, sigma) point as one single-round 'match'."""
    return f"sweep/seed={seed}/attack={attack}/sigma={sigma:g}"


def record_sweep(path: Path, cfg, ordered: list[dict], seed_data: dict) -> int:
    """Write pools, demonstrations, modifications, decisions, outcomes and episodes.

    Decisions are those of the ``defended`` learner (the oracle's are ground truth, not a
    learner's, and are not recorded). The round outcome of a point is refereed on the
    defended learner's decisions when it ran, else on the no-defence learner (which
    accepts everything). ``seed_data``: seed -> (clean pool, trusted set). Returns the
    number of messages written.
    """
    with (
        atomic_path(path, overwrite=True, suffix=".partial") as tmp,
        RecordingWriter(tmp, config=dataclasses.asdict(cfg)) as w,
    ):
        for seed, (pool, trusted) in seed_data.items():
            seed_match = f"sweep/seed={seed}"
            for t in pool:
                w.write_trajectory(t, role="pool", match=seed_match)
            for t in trusted:
                w.write_trajectory(t, role="trusted", match=seed_match)
        for r in ordered:
            match = point_match_id(r["seed"], r["attack"], r["sigma"])
            learners = [res["learner"] for res in r["results"]]
            w.write_match_event(
                MatchEvent(
                    match=match,
                    event="start",
                    expert=r["attack"],
                    learner=",".join(learners),
                    seed=r["seed"],
                )
            )
            for t in r["demos"]:
                w.write_demo(t, match=match)
            for m in r["mods"]:
                w.write_modification(m, match=match)
            by_name = {res["learner"]: res for res in r["results"]}
            refereed = by_name.get("defended") or by_name.get("no-defence") or r["results"][0]
            decisions = [dataclasses.replace(d, match=match) for d in refereed["decisions"]]
            for d in decisions:
                w.write_decision(d)
            for res in r["results"]:
                for ep in res["episodes"]:
                    w.write_eval_episode(ep)
                w.write_eval_stats(res["stats"], match=match, round=0, learner=res["learner"])
            verdict = referee(r["demos"], r["mods"], decisions)
            o_thr = decisions[0].o_thr if decisions else float("inf")
            f_thr = decisions[0].f_thr if decisions else float("inf")
            w.write_round(
                RoundOutcome(
                    match=match,
                    round=0,
                    sigma=r["sigma"],
                    o_thr=o_thr,
                    f_thr=f_thr,
                    n_demos=len(r["demos"]),
                    n_modified=len(r["mods"]),
                    n_modified_accepted=verdict.n_modified_accepted,
                    winner=verdict.winner,
                    mean_reward=refereed["stats"].mean,
                )
            )
            w.write_match_event(
                MatchEvent(
                    match=match,
                    event="end",
                    expert=r["attack"],
                    learner=",".join(learners),
                    seed=r["seed"],
                    status="complete",
                )
            )
        n = w.messages_written
    return n
