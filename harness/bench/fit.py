"""Row 9: one defended fit of a sweep point at paper scale (1,000 demonstrations, sigma 0.54
of them attacked): scoring, filtering and training, against plain behaviour cloning on the
same demonstrations, with the training of the partition policies shown both ways."""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np
import torch

from components import frechet
from components.attacks import CostScale, make_attack
from components.experts import HeuristicExpert
from components.learner import DefendedLearner
from components.policies import stack_transitions
from components.reward_grad import RewardModel
from components.training import train_bc, train_bc_many
from components.types import partition_bounds
from harness.bench.context import Context
from harness.bench.measure import best_of
from harness.bench.rows import Check, make_row
from harness.sweep.config import SweepConfig

__all__ = ["row_defended_fit"]

SIGMA = 0.54


def _partition_data(trajs, n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Every trajectory's partition i, stacked, for i < n (the data of the N policies)."""
    parts = []
    for i in range(n):
        obs, acts = [], []
        for t in trajs:
            b = partition_bounds(len(t), n)
            obs.append(t.obs[b[i] : b[i + 1]])
            acts.append(t.acts[b[i] : b[i + 1]])
        o, a = np.concatenate(obs), np.concatenate(acts)
        parts.append((o, a, np.ones(len(a), np.float32)))
    return parts


@dataclasses.dataclass(frozen=True)
class _FitTimes:
    """Wall (w_) and CPU (c_) seconds, best of the repeats, of the defended fit and what
    it is compared with, and the fit's decisions."""

    w_fit: float
    c_fit: float
    w_score: float
    w_bc: float
    c_bc: float
    w_stacked: float
    w_loop: float
    decisions: list[Any]


def _attacked(ctx: Context) -> tuple[list, list, list, list]:
    """The row's demonstrations, trusted set and the demonstrations attacked at
    :data:`SIGMA` (with the attack's modifications)."""
    s = ctx.sizes
    demos = ctx.heuristic("demos", s.fit_demos)
    trusted = ctx.heuristic("trusted", s.fit_trusted)
    expert = HeuristicExpert()
    attack = make_attack(
        "reward-gradient",
        expert=expert,
        scale=CostScale.fit(demos),
        reward_model=RewardModel.fit(demos, seed=0),
    )
    attacked, mods = attack.apply(demos, SIGMA, np.random.default_rng(0))
    return demos, trusted, attacked, mods


def _time_fits(ctx: Context, trusted, attacked, cfg, threads: int) -> _FitTimes:
    """The defended fit, its scoring, plain behaviour cloning and the partition policies
    (stacked and one by one), each on ``threads`` torch and numba threads."""
    repeat = ctx.sizes.fit_repeat
    prev_torch, prev_numba = torch.get_num_threads(), frechet.get_threads()
    torch.set_num_threads(threads)
    frechet.set_threads(threads)
    try:
        ctx.say(f"fresh defended learner on T_C of {len(trusted)}")
        fresh = DefendedLearner(trusted, cfg, seed=0)
        ctx.say(f"defended fit of {len(attacked)} demonstrations on {threads} threads")
        w_fit, c_fit, (_, decisions) = best_of(lambda: fresh.clone().fit(attacked), repeat)
        w_score, _, _ = best_of(lambda: fresh.scorer.score(attacked), repeat)
        obs, acts, w = stack_transitions(attacked)
        ctx.say("plain behaviour cloning on the same demonstrations")
        w_bc, c_bc, _ = best_of(
            lambda: train_bc(obs, acts, w, seed=0, epochs=cfg.epochs, min_updates=cfg.min_updates),
            repeat,
        )
        parts = _partition_data(attacked, cfg.n_partitions)
        ctx.say("the N partition policies: stacked vs one train_bc each")
        seeds = list(range(len(parts)))
        w_stacked, _, _ = best_of(
            lambda: train_bc_many(
                parts,
                [None] * len(parts),
                seeds=seeds,
                epochs=cfg.epochs,
                min_updates=cfg.min_updates,
            ),
            repeat,
        )
        w_loop, _, _ = best_of(
            lambda: [
                train_bc(o, a, ww, seed=k, epochs=cfg.epochs, min_updates=cfg.min_updates)
                for k, (o, a, ww) in enumerate(parts)
            ],
            repeat,
        )
    finally:
        torch.set_num_threads(prev_torch)
        frechet.set_threads(prev_numba)
    return _FitTimes(w_fit, c_fit, w_score, w_bc, c_bc, w_stacked, w_loop, decisions)


def row_defended_fit(ctx: Context) -> dict[str, Any]:
    _, trusted, attacked, mods = _attacked(ctx)
    cfg = SweepConfig().actor_config().learner  # the sweep's learner: 15 epochs
    threads = min(2, os.cpu_count() or 1)
    t = _time_fits(ctx, trusted, attacked, cfg, threads)
    accepted = sum(d.accepted for d in t.decisions) / max(1, len(t.decisions))
    n_steps = int(sum(len(tr) for tr in attacked))
    return make_row(
        "9",
        what=(
            f"one defended fit: {len(attacked)} demonstrations ({len(mods)} attacked at sigma "
            f"{SIGMA}), T_C of {len(trusted)}, scoring + filtering + training"
        ),
        measured=t.w_fit,
        baseline=t.w_bc,
        unit="s",
        measured_label=f"DefendedLearner.fit on {threads} threads",
        baseline_label=f"train_bc on every demonstration ({n_steps} samples) on {threads} threads",
        checks=[Check("seconds", t.w_fit, "<=", 5.0)],
        timed="wall seconds of the best of the repeats; the fresh learner (built once per "
        "seed and actor in a sweep) is not timed",
        details={
            "scoring_seconds": t.w_score,
            "fit_cpu_seconds": t.c_fit,
            "bc_cpu_seconds": t.c_bc,
            "partition_policies_stacked_seconds": t.w_stacked,
            "partition_policies_loop_seconds": t.w_loop,
            "accepted_fraction": accepted,
            "samples": n_steps,
        },
        notes=[
            f"scoring {t.w_score:.2f} s of the fit; the N partition policies trained as one "
            f"stacked model {t.w_stacked:.2f} s vs {t.w_loop:.2f} s as one train_bc each "
            f"({t.w_loop / t.w_stacked:.2f}x; equal results up to rounding); "
            f"{accepted:.0%} of the partitions accepted",
        ],
    )
