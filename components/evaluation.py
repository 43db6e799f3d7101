"""Seeded evaluation of any policy, with the statistics of the paper's Table 1.

Evaluation seeds start at :data:`EVAL_SEED_BASE`, far above any seed used to generate
training data (:data:`MAX_TRAIN_SEED`), so no evaluation episode is ever a training episode.

Match seeds below :data:`NARROW_SEEDS` (100) keep the reset seeds they always had (every
committed run is reproduced). Any larger 32-bit match seed draws its reset seeds from three
ranges far above those: training data from :data:`WIDE_TRAIN_BASE`, the learner's DAgger
rollouts from :data:`WIDE_DAGGER_BASE` and evaluation episodes from
:data:`WIDE_EVAL_BASE`, each a block per match seed, disjoint from one another and from
every range of the narrow seeds (all below 2**53, exact in a float64 too).
"""

from __future__ import annotations

import numpy as np

from components.env import ENV_ID, MAX_EPISODE_STEPS, Policy, rollout
from components.types import EvalStats, Trajectory

__all__ = [
    "EVAL_SEED_BASE",
    "MAX_MATCH_SEED",
    "MAX_TRAIN_SEED",
    "NARROW_SEEDS",
    "WIDE_DAGGER_BASE",
    "WIDE_EVAL_BASE",
    "WIDE_TRAIN_BASE",
    "eval_seeds",
    "evaluate",
    "iqm",
    "seed_interval",
    "stats_of",
]

MAX_TRAIN_SEED = 999_999
EVAL_SEED_BASE = 10_000_000
NARROW_SEEDS = 100
"""Match seeds below this keep the original layout of reset seeds (below 2**24)."""
MAX_MATCH_SEED = 2**32 - 1
"""The largest match seed: any unsigned 32-bit integer."""
WIDE_TRAIN_BASE = 2**40
"""Training reset seeds of a match seed s >= 100 start at ``WIDE_TRAIN_BASE + s * 10_000``
(its block of 10,000, as a narrow seed's; the last block ends below 2**46)."""
WIDE_DAGGER_BASE = 2**48
"""DAgger rollouts of a match seed s >= 100: ``WIDE_DAGGER_BASE + s * 100_000 + ...``
(below 2**50)."""
WIDE_EVAL_BASE = 2**50
"""Evaluation episodes of a match seed s >= 100: blocks from here (below 2**51)."""


def eval_seeds(n: int, offset: int = 0) -> list[int]:
    """``n`` evaluation seeds; ``offset`` selects a disjoint block (e.g. per round)."""
    if n < 1:
        raise ValueError(f"number of evaluation episodes must be >= 1, got {n}")
    return [EVAL_SEED_BASE + offset + k for k in range(n)]


def seed_interval(values) -> tuple[float, float]:
    """95% t-interval of the mean of per-seed values (a seed is one replicate: its own data,
    trusted set and evaluation episodes); nan for fewer than 2 seeds."""
    from scipy import stats

    v = np.asarray(values, np.float64)
    if len(v) < 2:
        return (float("nan"), float("nan"))
    half = float(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))
    return float(v.mean() - half), float(v.mean() + half)


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle half of ``values`` (a quarter trimmed from
    each end, as rliable reports beside the mean); nan for no values."""
    v = np.sort(np.asarray(values, np.float64))
    if v.size == 0:
        return float("nan")
    k = int(0.25 * v.size)
    return float(v[k : v.size - k].mean())


def stats_of(episodes: list[Trajectory]) -> EvalStats:
    return EvalStats.from_returns(
        [t.ret for t in episodes], [t.seed for t in episodes], [len(t) for t in episodes]
    )


def evaluate(
    policy: Policy,
    n_episodes: int = 100,
    *,
    offset: int = 0,
    max_steps: int = MAX_EPISODE_STEPS,
    env_id: str = ENV_ID,
    return_episodes: bool = False,
) -> EvalStats | tuple[EvalStats, list[Trajectory]]:
    """Roll ``policy`` out on ``n_episodes`` seeded evaluation episodes."""
    eps = rollout(
        policy, eval_seeds(n_episodes, offset), source="eval", max_steps=max_steps, env_id=env_id
    )
    st = stats_of(eps)
    return (st, eps) if return_episodes else st
