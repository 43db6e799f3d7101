"""Reset seeds of a run's training data, drawn from its match seeds, and the seeds allowed."""

from __future__ import annotations

from collections.abc import Sequence

from components.evaluation import (
    EVAL_SEED_BASE,
    MAX_MATCH_SEED,
    NARROW_SEEDS,
    WIDE_EVAL_BASE,
    WIDE_TRAIN_BASE,
    eval_seeds,
)

__all__ = [
    "CONFIRMATION_SEEDS",
    "DEVELOPMENT_SEEDS",
    "EVAL_BLOCK",
    "MAX_ATTACKER_SET",
    "MAX_POOL",
    "MAX_PROBE_EPISODES",
    "MAX_SET_SIZE",
    "PROBE_OFFSET",
    "SEED_BLOCK",
    "SEED_LIMIT",
    "attacker_seeds",
    "block_base",
    "check_seeds",
    "eval_offset",
    "pool_seeds",
    "probe_seeds",
    "sweep_eval_seeds",
    "trusted_seeds",
]

SEED_BLOCK = 10_000
"""Match seed s owns the reset seeds ``s * SEED_BLOCK .. (s + 1) * SEED_BLOCK - 1``: its
clean pool the first half, its trusted set the second."""
MAX_SET_SIZE = SEED_BLOCK // 2
"""The largest clean pool or trusted set that fits in its half of a block."""
SEED_LIMIT = MAX_MATCH_SEED + 1
"""Match seeds are in ``[0, SEED_LIMIT)`` = [0, 2**32): any unsigned 32-bit integer. Seeds
below :data:`~components.evaluation.NARROW_SEEDS` (100) own the blocks ``s * SEED_BLOCK``
(the last ends at ``MAX_TRAIN_SEED``, 999 999, below the evaluation seeds), as they always
have; a larger seed owns the block ``WIDE_TRAIN_BASE + s * SEED_BLOCK`` (from 2**40), so no
two seeds share a block and no training seed is an evaluation seed."""


def block_base(seed: int) -> int:
    """The first reset seed of match seed ``seed``'s block of training seeds."""
    seed = int(seed)
    base = 0 if seed < NARROW_SEEDS else WIDE_TRAIN_BASE
    return base + seed * SEED_BLOCK


def pool_seeds(seed: int, n: int) -> list[int]:
    """Reset seeds of a match's clean pool (the expert's data)."""
    base = block_base(seed)
    return [base + i for i in range(n)]


MAX_POOL = 4_000
"""The largest clean pool (and trusted set) a tournament may hold."""
PROBE_OFFSET = MAX_POOL
"""The best-response expert's probe episodes of match seed s are reset seeds
``s * SEED_BLOCK + PROBE_OFFSET + j``: in the pool's half of the block past every clean
pool a run may hold (:data:`MAX_POOL`), so they are training seeds of the expert's own,
never a pool's, a trusted set's or an evaluation episode's."""
MAX_ATTACKER_SET = 100
"""The most clean trajectories of its own a defence-aware attacker generates per seed."""
MAX_PROBE_EPISODES = MAX_SET_SIZE - PROBE_OFFSET - MAX_ATTACKER_SET
"""The most probe episodes that fit in the rest of the pool's half of a block (the last
:data:`MAX_ATTACKER_SET` seeds of that half are the attacker's own)."""


def attacker_seeds(seed: int, n: int) -> list[int]:
    """Reset seeds of the clean trajectories a defence-aware attacker generates for itself
    (its own copies of the learner's filter): the last seeds of the pool's half of the
    block, past the probe episodes, so disjoint from the pool, T_C and the evaluation."""
    if not 1 <= int(n) <= MAX_ATTACKER_SET:
        raise ValueError(f"the attacker's own set must be in [1, {MAX_ATTACKER_SET}], got {n}")
    top = block_base(seed) + MAX_SET_SIZE - 1
    return [top - i for i in range(int(n))]


def probe_seeds(seed: int, n: int) -> list[int]:
    """Reset seeds of the ``n`` episodes the best-response expert measures its surrogate
    learners on (see :data:`PROBE_OFFSET`)."""
    if not 0 <= int(n) <= MAX_PROBE_EPISODES:
        raise ValueError(f"probe episodes must be in [0, {MAX_PROBE_EPISODES}], got {n}")
    base = block_base(seed) + PROBE_OFFSET
    return [base + j for j in range(int(n))]


def trusted_seeds(seed: int, n: int) -> list[int]:
    """Reset seeds of the learner's trusted set: disjoint from every pool."""
    base = block_base(seed) + MAX_SET_SIZE
    return [base + i for i in range(n)]


def check_seeds(seeds: Sequence[int]) -> None:
    """Match seeds of a tournament or sweep: at least one, distinct, in ``[0, SEED_LIMIT)``."""
    if not seeds:
        raise ValueError("need at least one seed")
    if len(set(seeds)) != len(seeds) or any(not 0 <= int(s) < SEED_LIMIT for s in seeds):
        raise ValueError(f"seeds must be distinct and in [0, {SEED_LIMIT}), got {list(seeds)}")


EVAL_BLOCK = 10_000
"""Sweep seed s is evaluated on ``eval_seeds(n_eval, s * EVAL_BLOCK)``: at most this many
evaluation episodes per point, and no two seeds share one."""


def sweep_eval_seeds(seed: int, n_eval: int) -> list[int]:
    """The evaluation episodes of every point of sweep seed ``seed``: a seed is one
    replicate, with its own pool, trusted set, learner and evaluation episodes (the same
    at every sigma, so that a seed's points are compared on the same episodes)."""
    if not 1 <= int(n_eval) <= EVAL_BLOCK:
        raise ValueError(f"n_eval must be in [1, {EVAL_BLOCK}], got {n_eval}")
    return eval_seeds(int(n_eval), offset=eval_offset(seed))


FINAL_EVAL_OFFSET = 5_000_000
"""A tournament's final evaluations of a narrow match seed s are the evaluation seeds from
``FINAL_EVAL_OFFSET + s * EVAL_BLOCK`` on (its per-round evaluations use those below)."""
WIDE_FINAL_OFFSET = 2**46
"""The same for a match seed s >= 100, above its sweep blocks: ``WIDE_EVAL_BASE +
WIDE_FINAL_OFFSET + s * EVAL_BLOCK``."""


def eval_offset(seed: int, final: bool = False) -> int:
    """The offset (:func:`components.evaluation.eval_seeds`) of match seed ``seed``'s block
    of evaluation episodes: a sweep point's (``final`` False) or a tournament match's
    final evaluation (``final`` True)."""
    seed = int(seed)
    if seed < NARROW_SEEDS:
        return (FINAL_EVAL_OFFSET if final else 0) + seed * EVAL_BLOCK
    wide = WIDE_EVAL_BASE - EVAL_SEED_BASE + (WIDE_FINAL_OFFSET if final else 0)
    return wide + seed * EVAL_BLOCK


DEVELOPMENT_SEEDS: dict[str, tuple[int, ...]] = {
    "tournament": tuple(range(60, 69)),
    "sweep": (0, 1, 2),
    "sweep-pooled": (0, 1, 2, *range(50, 57)),
    "sweep-reject-count": (0, 1, 2, *range(50, 57)),
    "sweep-every-attack": (0, 1, 2),
    "sweep-guard": (0, 1, 2),
}
"""Seeds on which constants were chosen, per experiment: the game's defaults (memory, warm
updates, the strategies' bounds and arms, DAgger) on 60-62 and the best response's probe
and the paper rule's upper bound on 60-68, so that the default tournament's seeds 0-9
report; the defence's and the attack's constants (quantiles, beta_mid, the curve's action
weight, flip fraction) on the sweep's default seeds 0-2, which
therefore are the quick run and not a confirmation. ``sweep-pooled``: where the learner's
pooled start (``--partition-init pooled``) was found and compared with T_C's (sigma 0,
0.54 and 0.81, both attack forms), first pooled over every partition's data, then over
T_C alone; the option has no constant of its own. ``sweep-reject-count``: where the
demonstration-level count of rejected partitions (``--demo-max-rejected``) was compared
with the mean-occupancy threshold alone, and with it alone or with that threshold at T_C's
largest value (sigma 0 and 0.81, both attack forms). It was looked for because of seed 22
of the held-out set ``sweep``, where four modified demonstrations passed the threshold
with two or three of their partitions rejected. ``sweep-every-attack``: where the transition
check's constants (tolerance, floor) and the defence-aware attacks' (their grid, the
attacker's number of own sets) were chosen (``sweep-guard``: where the held-out guard's
number of held-out trajectories was chosen), and where every learner was first run against
every attack."""
CONFIRMATION_SEEDS: dict[str, tuple[int, ...]] = {
    "tournament": tuple(range(10, 20)),
    "sweep": tuple(range(20, 30)),
    "tournament-fresh": tuple(range(30, 40)),
    "sweep-pooled-all": tuple(range(40, 50)),
    "sweep-pooled": tuple(range(70, 80)),
    "sweep-reject-count": tuple(range(80, 100)),
    "sweep-every-attack": (*range(3, 10), 57, 58, 59),
    "tournament-every-attack": tuple(range(100, 110)),
    "sweep-guard": tuple(range(110, 120)),
}
"""Seeds of the headline runs, disjoint from every development seed; the constants were
frozen before these runs and not changed after. ``tournament-fresh``: a second set for the
game, first used after the paper rule's bound was changed on the development seeds (a
change looked for because of what seed 19 of the first set showed). ``sweep``: the
headline sweeps of the learner before its pooled start (``--partition-init trusted``).
``sweep-pooled-all``: those of the pooled start's first version, pooled over every
partition's accepted data (replaced by the pooled start over T_C alone, which keeps
accepted data in its own partition's policy). ``sweep-pooled``: the headline sweeps of the
pooled start over T_C, first run after it was chosen on its development seeds.
``sweep-reject-count``: the headline sweeps of the learner with the count of rejected
partitions, 20 seeds never used by any run before them (set at 20 before the run: on 70-79
even the oracle's margin over trusted-only had a 10-seed interval across 0).
``sweep-every-attack``: every learner against every attack, the ``robust`` variant (the
transition check) and the certified baseline included: the ten seeds below 100 that no
committed sweep had used. ``tournament-every-attack``: the default tournament since its
learner is the ``robust`` defence and its best response searches every attack, and every
learner move against every attack (``results/tournament-every-attack``,
``results/tournament-moves``): the first ten seeds past the original range, used by no run
before. ``sweep-guard``: the held-out guard (the ``guarded`` variant) against every attack,
beside ``robust`` and trusted-only: the next ten, used by no run before."""
