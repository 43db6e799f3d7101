"""Problem sizes of every row of ``lfd-arena bench``: the default and fast presets."""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = ["EARLIER_DEFAULT", "GIB", "PAPER_DEMOS", "PAPER_TRUSTED", "Sizes"]

EARLIER_DEFAULT: dict[str, Any] = dict(
    expert_strategies=("fixed", "paper", "exp3"),
    learner_strategies=("accept-all", "paper", "hedge"),
    seeds=(0, 1),
    rounds=4,
    n_pool=160,
    n_demos=40,
    n_trusted=5,
    n_eval=20,
    n_final_eval=1,
    references=False,
    memory="aggregate",
    dagger=0,
    epochs=6,
    min_updates=150,
)
"""The default tournament before the game gained re-decided memory, DAgger rounds, reference
matches and the final evaluation: 3 x 3 strategies, 2 seeds, 4 rounds of 40 demonstrations,
T_C of 5, 6 epochs / 150 updates, 20 evaluation episodes (the final evaluation, which it did
not have, is 1 episode). The round-rate target (a round <= 0.8 CPU-seconds, i.e. >= 150
rounds/min on 2 cores) is set on this configuration."""

PAPER_DEMOS = 1000
PAPER_TRUSTED = 1000
GIB = 1024**3


@dataclasses.dataclass(frozen=True)
class Sizes:
    """Problem sizes of every row (the fast and default presets, or your own)."""

    # row 1
    frechet_len: int = 50
    frechet_dim: int = 8
    sm_pairs: int = 100
    kernel_queries: int = 64
    kernel_refs: int = 1024
    kernel_repeat: int = 3
    # row 2
    round_demos: int = PAPER_DEMOS
    round_trusted: int = PAPER_TRUSTED
    round_repeat: int = 1
    # row 3
    eval_trusted: int = 20
    eval_episodes: int = 50
    # rows 3 and 4
    raw_steps: int = 25_000
    step_repeat: int = 3
    # row 4
    gen_trajectories: int = 100
    # rows 5-7 and 10
    tournament: dict[str, Any] = dataclasses.field(default_factory=lambda: dict(EARLIER_DEFAULT))
    """Rows 5 and 6: overrides of ``TournamentConfig(record=False, replay=False)``, or of
    ``TournamentConfig.fast(...)`` when ``tournament_fast`` (default: the earlier default
    tournament, :data:`EARLIER_DEFAULT`)."""
    tournament_fast: bool = False
    current_default: dict[str, Any] = dataclasses.field(default_factory=lambda: dict(seeds=(0,)))
    """Row 10: overrides of the default ``TournamentConfig(record=False, replay=False)``
    (default: its first seed, the 9 matches and the reference of that seed)."""
    throughput_runs: int = 2
    """Row 5: runs on 1 and on 2 CPUs, alternated (1, 2, 1, 2, ...); the best wall time of
    each is compared (one run moves by 10-20 % with the machine's load). Row 6's record-off
    runs are row 5's 2-CPU runs."""
    recording_pairs: int = 2
    """Row 6: (record off, record on) runs alternated; the best wall time of each is compared
    (one pair moves by several percent with the machine's load)."""
    memory_default: bool = True
    """Row 7 on the default tournament config (True) or on the row-6 config (False)."""
    memory_matches: int = 2
    """Row 7: matches of the default config run (0: all of them)."""
    idle_seconds: float = 2.0
    # row 8
    sweep_small: dict[str, Any] = dataclasses.field(
        default_factory=lambda: dict(seeds=(0,), sigmas=(0.0, 0.54))
    )
    """Row 8: the measured smaller sweep (overrides of the paper-scale SweepConfig)."""
    # row 9
    fit_demos: int = PAPER_DEMOS
    fit_trusted: int = 5
    """The sweep's T_C size."""
    fit_repeat: int = 1
    # scaling
    scaling_demos: tuple[int, ...] = (50, 100, 200, 400)
    scaling_trusted: int = 200
    scaling_lengths: tuple[int, ...] = (25, 50, 100)
    scaling_length_demos: int = 200
    scaling_length_trusted: int = 200
    scaling_repeat: int = 3

    @classmethod
    def default(cls, **kw: Any) -> Sizes:
        return cls(**kw)

    @classmethod
    def fast(cls, **kw: Any) -> Sizes:
        base: dict[str, Any] = dict(
            sm_pairs=20,
            kernel_queries=32,
            kernel_refs=512,
            kernel_repeat=3,
            round_demos=200,
            round_trusted=200,
            round_repeat=2,
            eval_trusted=10,
            eval_episodes=20,
            raw_steps=8000,
            step_repeat=2,
            gen_trajectories=30,
            tournament=dict(rounds=1),
            tournament_fast=True,
            current_default=dict(
                seeds=(0,),
                expert_strategies=("fixed",),
                learner_strategies=("paper",),
                rounds=2,
                n_pool=80,
                n_final_eval=10,
                dagger=2,
            ),
            throughput_runs=1,
            recording_pairs=1,
            memory_default=False,
            idle_seconds=1.5,
            fit_demos=100,
            scaling_demos=(25, 50, 100, 200),
            scaling_trusted=100,
            scaling_length_demos=100,
            scaling_length_trusted=100,
            scaling_repeat=2,
        )
        base.update(kw)
        return cls(**base)
