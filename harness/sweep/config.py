"""The sweep's configuration: every field a command-line option, checked when it is built."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from components.actor_records import ActorConfig
from components.adaptive import check_attack
from components.attacks import check_locality, check_sigma
from components.experts import is_expert_spec, load_expert
from components.guard import GUARD_HOLDOUT
from components.learner_config import (
    LearnerConfig,
    check_demo_max_rejected,
    check_partition_init,
)
from components.plugins import DEFENCE, load_plugin
from harness.minari_io import check_dataset_options
from harness.seeds import EVAL_BLOCK, MAX_SET_SIZE, check_seeds
from harness.sweep.paper import PAPER_SIGMAS

__all__ = [
    "DEFAULT_LEARNERS",
    "LEARNERS",
    "RESUMABLE",
    "SweepConfig",
    "SweepSettings",
    "config_of_recording",
]

N_PARTS = LearnerConfig().n_partitions
"""The sweep's learner's N (the sweep keeps Algorithm 1's default)."""

LEARNERS = (
    "no-defence",
    "trusted-only",
    "defended",
    "robust",
    "partition-rule",
    "repair",
    "certified",
    "guarded",
    "oracle",
)
"""The learner variants: BC on every demonstration, BC on T_C alone, Algorithm 1 with the
demonstration-level check, the same with the transition check
(:mod:`components.transitions`), Algorithm 1's per-partition rule alone, partition repair
(:mod:`components.repair`: partitions kept by their disagreement with a policy cloned from
the demonstrations themselves), the certified baseline (partition aggregation,
:mod:`components.certified`), ``robust`` behind the held-out guard (:mod:`components.guard`:
kept only where it agrees with a held-out part of T_C at least as often as T_C's policy,
else T_C alone) and the oracle (the referee's decisions from the ground
truth)."""

DEFAULT_LEARNERS = ("no-defence", "trusted-only", "defended", "robust", "partition-rule", "oracle")
"""The variants a sweep evaluates unless told: the quick default, with the defence this
project recommends (``robust``: ``defended``'s decisions and the transition check, one fit
more a point); ``repair`` and ``certified`` cost more fits a point (name them with
``--learners``)."""


@dataclasses.dataclass(frozen=True)
class SweepSettings:
    """The fields of a sweep's configuration, unchecked: as a finished sweep's
    ``sweep.json`` records them (read back without loading its expert).
    :class:`SweepConfig` is the same fields, checked, to run."""

    out: str = "out/sweep"
    """Output directory (sweep.json, report.md, plots, sweep.mcap)."""
    sigmas: tuple[float, ...] = PAPER_SIGMAS
    """Adversarial strengths sigma_adv to sweep (0 = clean)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Seeds: each gives its own clean pool, attack draws and network initialisation."""
    attack: str = "reward-gradient"
    """Modification strategy for Table 1 and the learner variants."""
    cost_attacks: tuple[str, ...] = (
        "reward-gradient",
        "state-noise",
        "action-noise",
        "reward-noise",
    )
    """Attacks compared by cost vs damage (no-defence learner; every learner variant with
    ``every_attack``)."""
    every_attack: bool = False
    """Every learner variant faces every attack of ``attack`` and ``cost_attacks`` (the
    reports then give each variant's worst case over attacks), not only ``attack``."""
    learners: tuple[str, ...] = DEFAULT_LEARNERS
    """Learner variants evaluated at every sigma."""
    expert: str = "heuristic"
    """'heuristic', 'sb3:PATH' (an SB3 MlpPolicy zip, read without unpickling) or
    'sb3-unpickle:PATH' (SB3's own loader: unpickles the zip, can run code from it) or
    'minari:DATASET' (the pool and T_C drawn from a Minari dataset's episodes)."""
    n_trajectories: int = 300
    """Clean pool size (demonstrations per point)."""
    n_trusted: int = 5
    """Trusted clean set T_C size (learner variants other than no-defence). Small on purpose:
    BC on 10 heuristic trajectories already matches the expert, leaving nothing to learn
    from the demonstrations."""
    n_eval: int = 100
    """Evaluation episodes per point."""
    epochs: int = 15
    """Behaviour-cloning epochs."""
    flip_frac: float = 0.8
    """Fraction of a modified trajectory's steps the attack alters (the swap: at most 0.5);
    with ``locality="partition"``, of the one partition it alters."""
    locality: str = "trajectory"
    """``trajectory``: the altered steps spread over the whole trajectory; ``partition``: one
    contiguous window inside one of the learner's partitions (the paper's footnote 2)."""
    min_updates: int = 600
    """At least this many gradient steps per behaviour-cloning fit."""
    partition_init: str = "pooled"
    """Where the learner's full fits of its partition policies start: ``pooled`` (one
    policy fitted first on T_C's trajectories whole; see LearnerConfig.partition_init) or
    ``trusted`` (T_C's policy of the partition, Algorithm 1 as written)."""
    demo_max_rejected: int | None = 1
    """The ``defended`` learner's demonstration-level check also rejects whole a
    demonstration of which the per-partition rule rejects more than this many partitions
    (None: only the mean-occupancy threshold; see LearnerConfig.demo_max_rejected)."""
    workers: int = 2
    """Learner actors (each uses one CPU), and the CPUs of the local Ray instance."""
    address: str = ""
    """Run the points on the Ray cluster at this address (also RAY_ADDRESS) instead."""
    record: bool = True
    """Write DIR/sweep.mcap (every demonstration, modification, decision, episode)."""
    overwrite: bool = False
    """Replace the results of an earlier sweep in ``out``."""
    max_recording_mb: int = 0
    """Refuse to start when the recording is estimated above this many MB (0: above the
    free space where it is written)."""
    max_memory_mb: int = 0
    """Refuse to start when the driver and actors are estimated to need more than this many
    MiB (0: more than this machine has available; on a cluster, no bound)."""
    trusted_dataset: str = ""
    """A Minari dataset (id or path) the learner's T_C is drawn from instead of the
    expert's rollouts ('': from the expert)."""


@dataclasses.dataclass(frozen=True)
class SweepConfig(SweepSettings):
    """Configuration of a sweep, checked when it is built; every field is a command-line
    option."""

    def __post_init__(self) -> None:
        if not self.sigmas:
            raise ValueError("need at least one sigma")
        for s in self.sigmas:
            check_sigma(s)
        check_seeds(self.seeds)
        for a in (self.attack, *self.cost_attacks):
            check_attack(a)  # a built-in name, a module:Name ref or an entry point
        for name in self.learners:
            if name not in LEARNERS:  # a plug-in defence (components.plugins)
                load_plugin(DEFENCE, name, LEARNERS)
        if not (2 <= self.n_trajectories <= MAX_SET_SIZE):
            raise ValueError(
                f"n_trajectories must be in [2, {MAX_SET_SIZE}], got {self.n_trajectories}"
            )
        if not (1 <= self.n_trusted <= MAX_SET_SIZE):
            raise ValueError(f"n_trusted must be in [1, {MAX_SET_SIZE}], got {self.n_trusted}")
        if not (1 <= self.n_eval <= EVAL_BLOCK):
            raise ValueError(f"n_eval must be in [1, {EVAL_BLOCK}], got {self.n_eval}")
        if self.epochs < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs}")
        if self.min_updates < 1:
            raise ValueError(f"min_updates must be >= 1, got {self.min_updates}")
        if not (0.0 < self.flip_frac <= 1.0):
            raise ValueError(f"flip_frac must be in (0, 1], got {self.flip_frac!r}")
        if "guarded" in self.learners and self.n_trusted <= GUARD_HOLDOUT:
            raise ValueError(
                f"the guarded learner holds out {GUARD_HOLDOUT} of T_C's trajectories: "
                f"n_trusted must be > {GUARD_HOLDOUT}, got {self.n_trusted}"
            )
        check_locality(self.locality)
        check_partition_init(self.partition_init)
        check_demo_max_rejected(self.demo_max_rejected, N_PARTS)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        for name in ("max_recording_mb", "max_memory_mb"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not is_expert_spec(self.expert):
            raise ValueError(
                f"unknown expert {self.expert!r}; use 'heuristic', 'sb3:PATH', "
                f"'sb3-unpickle:PATH' or 'minari:DATASET'"
            )
        load_expert(self.expert)  # a bad model file is named before any work starts
        check_dataset_options(
            self.expert,
            self.trusted_dataset,
            n_pool=self.n_trajectories,
            n_trusted=self.n_trusted,
        )

    def actor_config(self) -> ActorConfig:
        """What the sweep's expert and learner actors are built with: Algorithm 1 with its
        default parameters but the sweep's epochs and gradient steps."""
        return ActorConfig(
            expert=self.expert,
            trusted_dataset=self.trusted_dataset,
            attack=self.attack,
            flip_frac=self.flip_frac,
            locality=self.locality,
            n_pool=self.n_trajectories,
            n_trusted=self.n_trusted,
            learner=LearnerConfig(
                epochs=self.epochs,
                min_updates=self.min_updates,
                partition_init=self.partition_init,
                demo_max_rejected=self.demo_max_rejected,
            ),
        )

    @classmethod
    def fast(cls, **overrides: Any) -> SweepConfig:
        """A preset that runs in well under a minute (for tests and smoke runs)."""
        base: dict[str, Any] = dict(
            sigmas=(0.0, 0.54),
            seeds=(0,),
            n_trajectories=30,
            n_trusted=5,
            n_eval=6,
            epochs=3,
            min_updates=60,
            cost_attacks=("reward-gradient",),
            learners=("no-defence", "defended"),
        )
        base.update(overrides)
        return cls(**base)


def config_of_recording(config: dict[str, Any], out: Path, runtime: dict[str, Any]) -> SweepConfig:
    """The sweep's configuration read back from its recording, for ``--resume``."""
    fields = {f.name: f for f in dataclasses.fields(SweepConfig)}
    unknown = sorted(set(config) - set(fields))
    if unknown:
        raise ValueError(
            f"cannot resume: the recording's configuration has unknown key(s) "
            f"{', '.join(unknown)}; it was made by another version"
        )
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in config.items()}
    # a recording made before the pooled start existed was made with T_C's start
    values.setdefault("partition_init", "trusted")
    # and one made before the count of rejected partitions existed, without it
    values.setdefault("demo_max_rejected", None)
    # and one made before every_attack existed, with the run's attack alone per variant
    values.setdefault("every_attack", False)
    return SweepConfig(**{**values, **runtime, "out": str(out), "overwrite": False})


RESUMABLE = ("address", "workers", "max_recording_mb", "max_memory_mb")
"""Options that may be given with ``--resume`` (they do not change results)."""
