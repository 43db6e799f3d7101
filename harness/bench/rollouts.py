"""Rows of rolling out policies: 3 (a learned chained policy evaluated) and 4 (heuristic
trajectories generated), each against raw random-action stepping of the environment."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
import torch

from components.env import MAX_EPISODE_STEPS, make_env
from components.evaluation import evaluate
from components.experts import HeuristicExpert, generate_trajectories
from components.learner import DefendedLearner
from components.learner_config import LearnerConfig
from components.types import EvalStats, Trajectory
from harness.bench.context import Context
from harness.bench.rows import Check, make_row

__all__ = ["raw_step_rate", "row_generation", "row_policy_eval"]


def raw_step_rate(n_steps: int, seed: int = 0) -> tuple[float, int]:
    """(steps/s, steps) of ``make_env()`` stepped with uniformly random actions, reset on
    termination (or after 1000 steps)."""
    env = make_env()
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, 4, size=n_steps)
    try:
        t0 = time.perf_counter()
        env.reset(seed=seed)
        k = 0
        ep = 0
        for i in range(n_steps):
            _, _, term, _, _ = env.step(int(acts[i]))
            k += 1
            if term or k >= MAX_EPISODE_STEPS:
                ep += 1
                env.reset(seed=seed + ep)
                k = 0
        dt = time.perf_counter() - t0
    finally:
        env.close()
    return n_steps / dt, n_steps


def _step_rate(run: Callable[[], Sequence[Any]]) -> tuple[float, int]:
    """(steps/s, steps) of one call of ``run``, which returns the episodes it rolled out."""
    t = time.perf_counter()
    episodes = run()
    dt = time.perf_counter() - t
    steps = sum(len(e) for e in episodes)
    return steps / dt, steps


def _interleaved(
    ctx: Context, subject: Callable[[int], tuple[float, int]], label: str
) -> tuple[list[tuple[float, int]], list[tuple[float, int]], float, float]:
    """Alternate raw stepping and ``subject`` ``step_repeat`` times: (subject runs, raw runs,
    the best subject rate, the best raw rate)."""
    subj, raw = [], []
    for r in range(ctx.sizes.step_repeat):
        ctx.say(f"raw stepping ({r + 1}/{ctx.sizes.step_repeat})")
        raw.append(raw_step_rate(ctx.sizes.raw_steps, seed=1000 + r))
        ctx.say(f"{label} ({r + 1}/{ctx.sizes.step_repeat})")
        subj.append(subject(r))
    return subj, raw, max(r for r, _ in subj), max(r for r, _ in raw)


def row_policy_eval(ctx: Context) -> dict[str, Any]:
    s = ctx.sizes
    trusted = ctx.heuristic("trusted", s.eval_trusted)
    ctx.say(f"DefendedLearner on {len(trusted)} trusted, epochs=1")
    # Training is not timed; one torch thread avoids OpenMP spinning on a busy machine.
    prev_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    try:
        policy = DefendedLearner(trusted, LearnerConfig(epochs=1), seed=0).policy
    finally:
        torch.set_num_threads(prev_threads)
    t_build = time.perf_counter() - t0

    def subject(r: int) -> tuple[float, int]:
        return _step_rate(
            lambda: cast(
                tuple[EvalStats, list[Trajectory]],
                evaluate(policy, s.eval_episodes, offset=r * s.eval_episodes, return_episodes=True),
            )[1]
        )

    subj, raw, measured, baseline = _interleaved(ctx, subject, "policy evaluation")
    return make_row(
        "3",
        what="policy evaluation: learned chained policy acting",
        measured=measured,
        baseline=baseline,
        unit="steps/s",
        measured_label=(
            f"evaluate(DefendedLearner(T_C of {len(trusted)}, LearnerConfig(epochs=1))"
            f".policy, {s.eval_episodes} episodes)"
        ),
        baseline_label="make_env() stepped with random actions, one env",
        checks=[Check("ratio", measured / baseline, ">=", 0.5)],
        timed=(
            f"best of {s.step_repeat} interleaved runs each: components.evaluation.evaluate "
            f"({s.eval_episodes} seeded episodes, lock-step batched rollout incl. resets and "
            f"trajectory assembly) vs {s.raw_steps} raw env.step calls with random actions "
            f"(resets included); building the learner ({t_build:.1f} s) not timed"
        ),
        details={
            "policy_runs": subj,
            "raw_runs": raw,
            "learner_build_seconds": t_build,
            "mean_episode_steps": float(np.mean([n for _, n in subj])) / s.eval_episodes,
        },
    )


def row_generation(ctx: Context) -> dict[str, Any]:
    s = ctx.sizes
    expert = HeuristicExpert()

    def subject(r: int) -> tuple[float, int]:
        seeds = range(900_000 + r * s.gen_trajectories, 900_000 + (r + 1) * s.gen_trajectories)
        return _step_rate(lambda: generate_trajectories(expert, seeds))

    subj, raw, measured, baseline = _interleaved(ctx, subject, "heuristic generation")
    return make_row(
        "4",
        what="clean-trajectory generation with the heuristic expert",
        measured=measured,
        baseline=baseline,
        unit="steps/s",
        measured_label=f"generate_trajectories(HeuristicExpert(), {s.gen_trajectories} seeds)",
        baseline_label="make_env() stepped with random actions, one env",
        checks=[Check("ratio", measured / baseline, ">=", 0.8)],
        timed=(
            f"best of {s.step_repeat} interleaved runs each: generate_trajectories on "
            f"{s.gen_trajectories} fresh seeds (workers=1, incl. resets and Trajectory records) "
            f"vs {s.raw_steps} raw env.step calls with random actions"
        ),
        details={"generation_runs": subj, "raw_runs": raw},
    )
