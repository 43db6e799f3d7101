"""Typed, validated configuration of a tournament, and its TOML file.

Every field of :class:`TournamentConfig` can be set in a TOML file (``--config``, keys at
the top level or under ``[tournament]``, :func:`load_toml`) and overridden on the command
line (:mod:`harness.cli.tournament`). Unknown keys, wrong types and values out of range are
one-line errors. A learner strategy given by a former name (``no-defence``, now
``accept-all``: :data:`~components.strategies.RENAMED_LEARNER_STRATEGIES`) is mapped to its
current name, with one line on stderr; so is one in a recording's run configuration read
back by ``--resume``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from pathlib import Path
from typing import Any

from components.actor_records import ActorConfig
from components.adaptive import ALL_ATTACKS, check_attack
from components.attacks import check_locality, check_sigma
from components.env import check_env_id
from components.experts import is_expert_spec, load_expert
from components.learner_config import MEMORIES, LearnerConfig, check_partition_init
from components.strategies import (
    DEFAULT_SIGMA_GRID,
    check_expert_strategy,
    check_learner_strategy,
)
from harness.minari_io import check_dataset_options
from harness.seeds import CONFIRMATION_SEEDS, MAX_POOL, MAX_PROBE_EPISODES, check_seeds
from harness.seeds import DEVELOPMENT_SEEDS as SEEDS_OF_DEVELOPMENT
from harness.tournament.config_compat import FORMER_DEFAULTS, announce_renamed, current_names

PROBE_LEARNERS = ("bc", "algorithm-1")
"""The surrogates the best response's probe may measure its arms on."""

__all__ = ["DEVELOPMENT_SEEDS", "TOURNAMENT_HINTS", "TournamentConfig", "load_toml"]


DEVELOPMENT_SEEDS: tuple[int, ...] = SEEDS_OF_DEVELOPMENT["tournament"]
"""Match seeds on which the game's defaults (memory, warm updates, the strategies' bounds
and arms, DAgger) were chosen. The default seeds (100-109,
``CONFIRMATION_SEEDS["tournament-every-attack"]``), disjoint from these and from every seed
a run used before, are the ones the README reports: no constant was chosen on them."""


def _doc(text: str) -> dict[str, str]:
    return {"help": text}


@dataclasses.dataclass(frozen=True)
class TournamentConfig:
    """A tournament: every expert strategy against every learner strategy, times seeds."""

    expert_strategies: tuple[str, ...] = dataclasses.field(
        default=("fixed", "paper", "best"),
        metadata=_doc(
            "expert strategies: fixed, fixed:SIGMA, fixed:SIGMA:ATTACK, paper, random, exp3, "
            "regret, best"
        ),
    )
    learner_strategies: tuple[str, ...] = dataclasses.field(
        default=("accept-all", "paper", "hedge"),
        metadata=_doc(
            "learner strategies: accept-all (Algorithm 1's learner accepting every partition: "
            "no defence), fixed, fixed:SCALE, paper, self-check (the paper rule on the learner's "
            "own check of T_C, no referee), hedge, regret"
        ),
    )
    seeds: tuple[int, ...] = dataclasses.field(
        default=CONFIRMATION_SEEDS["tournament-every-attack"], metadata=_doc("match seeds")
    )
    rounds: int = dataclasses.field(default=8, metadata=_doc("rounds per match"))
    attack: str = dataclasses.field(
        default="reward-gradient",
        metadata=_doc(
            "modification strategy: reward-gradient, reward-gradient-swap, state-noise, "
            "action-noise, reward-noise, one that knows the defence (adaptive-gradient, "
            "mimicry, adaptive-state, low-intensity), or a plug-in: module:Name or an entry "
            "point's name (docs/plugins.md)"
        ),
    )
    expert: str = dataclasses.field(
        default="heuristic",
        metadata=_doc(
            "'heuristic', 'sb3:PATH' (an SB3 DQN/PPO/A2C MlpPolicy zip, read without "
            "unpickling) or 'sb3-unpickle:PATH' (SB3's own loader, which unpickles the zip "
            "and can run code from it: only for files you trust; see --allow-unpickle) or "
            "'minari:DATASET' (the pool drawn from a Minari dataset's episodes, by id or path; "
            "needs dagger 0)"
        ),
    )
    trusted_dataset: str = dataclasses.field(
        default="",
        metadata=_doc(
            "a Minari dataset (id or path) whose episodes give the learner's trusted set T_C "
            "instead of the expert's rollouts (empty: the expert's)"
        ),
    )
    env: str = dataclasses.field(default="LunarLander-v3", metadata=_doc("environment id"))
    fixed_sigma: float = dataclasses.field(
        default=0.54, metadata=_doc("sigma of the 'fixed' expert")
    )
    expert_attacks: tuple[str, ...] = dataclasses.field(
        default=ALL_ATTACKS,
        metadata=_doc(
            "attacks the 'best' expert searches over (with its sigmas; default: every attack, "
            "the defence-aware ones included; plug-ins by module:Name or entry point); "
            "empty: the run's attack only"
        ),
    )
    probe_learner: str = dataclasses.field(
        default="algorithm-1",
        metadata=_doc(
            "the surrogate the 'best' expert probes its arms on: 'bc' (behaviour cloning on "
            "everything, the learner that accepts all) or 'algorithm-1' (Algorithm 1 with its "
            "default filter, built on a trusted set of the attacker's own)"
        ),
    )
    probe_episodes: int = dataclasses.field(
        default=20,
        metadata=_doc(
            "before its matches the 'best' expert measures each of its arms on a surrogate "
            "learner (behaviour cloning on its whole pool modified by the arm) over this many "
            "episodes of its own, and starts from those rewards; 0: no probe, uniform start"
        ),
    )
    probe_demos: int = dataclasses.field(
        default=40,
        metadata=_doc(
            "the probe's surrogate learns from this many of the expert's pool trajectories, "
            "those of the first round (0, or more than the pool holds: the whole pool)"
        ),
    )
    reward_only: bool = dataclasses.field(
        default=False, metadata=_doc("the expert sees only the learner's reward, not win/loss")
    )
    n_pool: int = dataclasses.field(
        default=320,
        metadata=_doc(
            "clean trajectories the expert holds (rounds x n_demos: no demonstration is sent twice)"
        ),
    )
    n_demos: int = dataclasses.field(default=40, metadata=_doc("demonstrations sent per round"))
    n_trusted: int = dataclasses.field(default=5, metadata=_doc("trusted clean set T_C size"))
    n_eval: int = dataclasses.field(default=20, metadata=_doc("evaluation episodes per round"))
    n_final_eval: int = dataclasses.field(
        default=100,
        metadata=_doc(
            "evaluation episodes of every match's last policy (and of the "
            "references), on seeds of the match's seed"
        ),
    )
    references: bool = dataclasses.field(
        default=True,
        metadata=_doc(
            "per seed, also play the references: trusted-only and the "
            "clean (sigma 0) learner of the same size"
        ),
    )
    memory: str = dataclasses.field(
        default="redecide",
        metadata=_doc(
            "the learner's memory across rounds: redecide (every demonstration "
            "decided again each round) or aggregate (accepted once, kept for good)"
        ),
    )
    dagger: int = dataclasses.field(
        default=8,
        metadata=_doc(
            "DAgger rollouts of the learner's policy per round, labelled by "
            "the (possibly lying) expert and filtered like demonstrations"
        ),
    )
    n_partitions: int = dataclasses.field(default=5, metadata=_doc("partitions N per trajectory"))
    beta_hi: float = dataclasses.field(
        default=1.0, metadata=_doc("weight of a partition accepted on both distances")
    )
    beta_mid: float = dataclasses.field(
        default=0.25, metadata=_doc("weight of a partition accepted on one distance")
    )
    flip_frac: float = dataclasses.field(
        default=0.8,
        metadata=_doc(
            "fraction of a modified demo's steps altered (with --locality partition: of the "
            "one partition altered)"
        ),
    )
    locality: str = dataclasses.field(
        default="trajectory",
        metadata=_doc(
            "where an attack alters a demo: 'trajectory' (spread over all of it) or "
            "'partition' (one contiguous window inside one of the learner's partitions)"
        ),
    )
    partition_init: str = dataclasses.field(
        default="pooled",
        metadata=_doc(
            "where the learner's full fits start: 'pooled' (one policy fitted on T_C whole, "
            "as the sweep's learner) or 'trusted' (T_C's policy of each partition)"
        ),
    )
    demo_max_rejected: int = dataclasses.field(
        default=1,
        metadata=_doc(
            "reject a demonstration whole when the per-partition rule rejects more than this "
            "many of its partitions (-1: no such count)"
        ),
    )
    transitions: bool = dataclasses.field(
        default=True,
        metadata=_doc(
            "the learner's transition check: reject whole a demonstration whose steps T_C's "
            "physics cannot explain (the sweep's 'robust' defence)"
        ),
    )
    epochs: int = dataclasses.field(default=6, metadata=_doc("behaviour-cloning epochs per update"))
    min_updates: int = dataclasses.field(
        default=600, metadata=_doc("at least this many gradient steps per policy fit")
    )
    warm_updates: int = dataclasses.field(
        default=150,
        metadata=_doc(
            "redecide: gradient steps of a policy whose data only grew, "
            "from its current weights (0: always retrain from T_C's)"
        ),
    )
    evaluators: int = dataclasses.field(
        default=2, metadata=_doc("evaluator actors shared by all matches")
    )
    max_active: int = dataclasses.field(
        default=0, metadata=_doc("matches in flight at once (0: one per CPU of the cluster)")
    )
    num_cpus: int = dataclasses.field(
        default=0, metadata=_doc("CPUs of the local Ray instance (0: all of this machine's)")
    )
    address: str = dataclasses.field(
        default="",
        metadata=_doc(
            "join an existing Ray cluster at ADDR (also RAY_ADDRESS); empty: start a local instance"
        ),
    )
    out: str = dataclasses.field(
        default="runs", metadata=_doc("parent directory of runs/<run-id>/")
    )
    run_id: str = dataclasses.field(default="", metadata=_doc("run id (default: a timestamp)"))
    record: bool = dataclasses.field(default=True, metadata=_doc("write the MCAP recording"))
    max_memory_mb: int = dataclasses.field(
        default=0,
        metadata=_doc(
            "refuse to start when the driver and actors are estimated to need more than this "
            "many MiB (0: more than this machine has available; on a cluster, no bound)"
        ),
    )
    max_recording_mb: int = dataclasses.field(
        default=0,
        metadata=_doc(
            "refuse to start when the recording is estimated above this many MB (0: above "
            "the free space where it is written; a bound replaces that check)"
        ),
    )
    replay: bool = dataclasses.field(default=True, metadata=_doc("write the Rerun .rrd replay"))

    def __post_init__(self) -> None:
        renamed = current_names(self.learner_strategies)
        object.__setattr__(self, "learner_strategies", renamed[0])
        self._check_names()
        if self.memory not in MEMORIES:
            raise ValueError(f"unknown memory {self.memory!r}; choose from {', '.join(MEMORIES)}")
        check_env_id(self.env)
        if not is_expert_spec(self.expert):
            raise ValueError(
                f"unknown expert {self.expert!r}; use 'heuristic', 'sb3:PATH', "
                f"'sb3-unpickle:PATH' or 'minari:DATASET'"
            )
        load_expert(self.expert)  # a bad model file is named before any actor starts
        check_dataset_options(
            self.expert,
            self.trusted_dataset,
            n_pool=self.n_pool,
            n_trusted=self.n_trusted,
            dagger=self.dagger,
        )
        check_sigma(self.fixed_sigma)
        check_seeds(self.seeds)
        for name, lo in (
            ("rounds", 1),
            ("n_pool", 2),
            ("n_demos", 1),
            ("n_trusted", 2),
            ("n_eval", 1),
            ("n_final_eval", 1),
            ("n_partitions", 1),
            ("epochs", 1),
            ("min_updates", 1),
            ("warm_updates", 0),
            ("dagger", 0),
            ("probe_episodes", 0),
            ("probe_demos", 0),
            ("evaluators", 1),
            ("max_active", 0),
            ("num_cpus", 0),
            ("max_recording_mb", 0),
            ("max_memory_mb", 0),
        ):
            if getattr(self, name) < lo:
                raise ValueError(f"{name} must be >= {lo}, got {getattr(self, name)}")
        if self.n_demos > self.n_pool:
            raise ValueError(f"n_demos ({self.n_demos}) cannot exceed n_pool ({self.n_pool})")
        if self.n_pool > MAX_POOL or self.n_trusted > MAX_POOL:
            raise ValueError(f"n_pool and n_trusted must be <= {MAX_POOL}")
        if self.probe_learner not in PROBE_LEARNERS:
            raise ValueError(
                f"probe_learner must be one of {', '.join(PROBE_LEARNERS)}, "
                f"got {self.probe_learner!r}"
            )
        if self.probe_episodes > MAX_PROBE_EPISODES:
            raise ValueError(
                f"probe_episodes must be <= {MAX_PROBE_EPISODES}, got {self.probe_episodes}"
            )
        if self.dagger > 100:
            raise ValueError(f"dagger must be <= 100 rollouts per round, got {self.dagger}")
        for name in ("beta_hi", "beta_mid"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not (0.0 < self.flip_frac <= 1.0):
            raise ValueError(f"flip_frac must be in (0, 1], got {self.flip_frac!r}")
        check_locality(self.locality)
        check_partition_init(self.partition_init)
        if not -1 <= self.demo_max_rejected < self.n_partitions:
            raise ValueError(
                f"demo_max_rejected must be -1 (none) or in [0, {self.n_partitions}), "
                f"got {self.demo_max_rejected}"
            )
        if self.run_id and (("/" in self.run_id) or self.run_id.startswith(".")):
            raise ValueError(f"run_id must be a plain directory name, got {self.run_id!r}")
        announce_renamed(renamed[1])  # only once every check passed: an error stays one line

    def _check_names(self) -> None:
        """The strategies' and attacks' names: known, and each list without repeats."""
        for name, kind in (
            (self.expert_strategies, "expert strategy"),
            (self.learner_strategies, "learner strategy"),
        ):
            if not name:
                raise ValueError(f"need at least one {kind}")
            for s in name:
                if kind == "expert strategy":
                    check_expert_strategy(s, check_attack=check_attack)
                else:
                    check_learner_strategy(s)
            if len(set(name)) != len(name):
                raise ValueError(f"{kind} names must be distinct, got {list(name)}")
        for a in (self.attack, *self.expert_attacks):
            check_attack(a)  # a built-in name, a module:Name ref or an entry point
        if len(set(self.expert_attacks)) != len(self.expert_attacks):
            raise ValueError(f"expert_attacks must be distinct, got {list(self.expert_attacks)}")

    @classmethod
    def fast(cls, **overrides: Any) -> TournamentConfig:
        """A tiny preset for tests and smoke runs."""
        base: dict[str, Any] = dict(
            expert_strategies=("fixed", "paper"),
            learner_strategies=("accept-all", "fixed"),
            seeds=(0,),
            rounds=2,
            n_pool=24,
            n_demos=12,
            n_trusted=6,
            n_eval=4,
            n_final_eval=4,
            epochs=2,
            min_updates=40,
            warm_updates=20,
            dagger=0,
            replay=False,
            # one attack of each kind: a best response's probe of all 18 arms is the slow part
            expert_attacks=("reward-gradient", "adaptive-gradient"),
        )
        base.update(overrides)
        return cls(**base)

    @classmethod
    def figure3(cls, **overrides: Any) -> TournamentConfig:
        """The paper's Figure 3 through the game: fixed experts at the sigmas of Table 1,
        each against no defence (``accept-all``) and the paper's threshold rule (the best
        defending learner strategy on the development seeds); the references as in every
        tournament."""
        base: dict[str, Any] = dict(
            expert_strategies=tuple(f"fixed:{s:g}" for s in DEFAULT_SIGMA_GRID),
            learner_strategies=("accept-all", "paper"),
        )
        base.update(overrides)
        return cls(**base)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def actor_config(self) -> ActorConfig:
        """What the expert and learner actors of this tournament are built with."""
        return ActorConfig(
            expert=self.expert,
            trusted_dataset=self.trusted_dataset,
            attack=self.attack,
            flip_frac=self.flip_frac,
            locality=self.locality,
            n_pool=self.n_pool,
            n_trusted=self.n_trusted,
            n_demos=self.n_demos,
            learner=LearnerConfig(
                n_partitions=self.n_partitions,
                beta_hi=self.beta_hi,
                beta_mid=self.beta_mid,
                epochs=self.epochs,
                min_updates=self.min_updates,
                memory=self.memory,
                warm_updates=self.warm_updates,
                partition_init=self.partition_init,
                demo_max_rejected=None if self.demo_max_rejected < 0 else self.demo_max_rejected,
                transitions=self.transitions,
            ),
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TournamentConfig:
        """The inverse of :meth:`to_dict` (e.g. the config read back from a recording); a
        key that an older version did not write takes the value that version played
        (:data:`FORMER_DEFAULTS`), not today's default."""
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - fields)
        if unknown:
            raise ValueError(f"unknown config key(s): {', '.join(unknown)}")
        return cls(**{k: _coerce(k, v) for k, v in {**FORMER_DEFAULTS, **data}.items()})


TOURNAMENT_HINTS = typing.get_type_hints(TournamentConfig)
"""Field name -> type of :class:`TournamentConfig` (what a TOML value or a flag must be)."""


def _coerce(name: str, value: Any) -> Any:
    """Check a TOML value against the field's type (no silent conversions)."""
    hint = TOURNAMENT_HINTS[name]
    origin = typing.get_origin(hint)
    if origin is tuple:
        (item,) = {a for a in typing.get_args(hint) if a is not Ellipsis}
        if not isinstance(value, list | tuple):
            raise ValueError(
                f"config key {name!r} must be a list of {item.__name__}, got {type(value).__name__}"
            )
        return tuple(_scalar(name, v, item) for v in value)
    return _scalar(name, value, hint)


def _scalar(name: str, value: Any, typ: type) -> Any:
    if typ is bool:
        if not isinstance(value, bool):
            raise ValueError(f"config key {name!r} must be true or false, got {value!r}")
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"config key {name!r} must be an integer, got {value!r}")
        return value
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"config key {name!r} must be a number, got {value!r}")
        return float(value)
    if typ is str:
        if not isinstance(value, str):
            raise ValueError(f"config key {name!r} must be a string, got {value!r}")
        return value
    raise TypeError(f"unsupported field type {typ}")  # pragma: no cover


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file into validated field values (not yet a config)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config file {str(p)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except (ValueError, RecursionError) as exc:  # also bad UTF-8, too deep, a huge integer
        raise ValueError(f"config file {str(p)!r} is not valid TOML: {exc}") from None
    if set(data) == {"tournament"} and isinstance(data["tournament"], dict):
        data = data["tournament"]
    fields = {f.name for f in dataclasses.fields(TournamentConfig)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ValueError(f"unknown config key(s) in {str(p)!r}: {', '.join(unknown)}")
    return {k: _coerce(k, v) for k, v in data.items()}
