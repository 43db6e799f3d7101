"""The adversarial expert's modification strategies.

Every attack takes the clean trajectories, a strength ``sigma`` (the fraction of
trajectories modified, Algorithm 2's sigma_adv) and a ``numpy.random.Generator``, and
returns the demonstrations as the learner receives them (all of them, in the original
order, modified ones under their original ids) plus one :class:`Modification` per
modified trajectory — the ground truth, for the referee and the recording only.

Modification cost (comparable across attacks): for each altered step, the L2 norm of the
state change in units of the clean pool's per-dimension standard deviation, plus 1 if the
action changed, plus the absolute reward change in units of the clean reward's standard
deviation. A copied state costs its distance from the state it overwrote.

The reward-gradient attack (Algorithm 2) and the choices that make it bite
---------------------------------------------------------------------------
For each selected trajectory: Delta = reward gradient w.r.t. each state
(:mod:`components.reward_grad`); for ``n_flips`` iterations take the unused step of
maximum Delta (s_max) and the unused step of minimum Delta (s_min), write s_min in place of
s_max, and overwrite that step's action with a' != Pi(s_max); both steps are then used.

Choices left free by the paper, and ours:

- Gradient source: a learned reward model r(s, a) (the analytic shaping gradient has the
  same norm almost everywhere).
- n_flips: a fraction ``flip_frac`` of each selected trajectory's steps. A few dozen flips
  per trajectory are outvoted by the clean neighbours of each poisoned state; the attack
  bites when a large share of a trajectory is relabelled.
- a': the "opposite" action of the expert at the copied state (main engine <-> no-op,
  left <-> right), chosen so that a' != Pi(s_max) as the algorithm demands. Consistent
  wrong labels add up across trajectories; random wrong labels spread over three actions
  and cancel.
- sigma scales the number of trajectories (Algorithm 2); with ``scale_flips`` it also
  scales ``flip_frac`` (stealthier at low strength).

Locality
--------
``locality="trajectory"`` (the default) spreads an attack's altered steps over the whole
trajectory. ``locality="partition"`` confines them to one contiguous window inside one of
the learner's ``n_partitions`` equal partitions (:func:`partition_bounds`), as the paper's
footnote 2 assumes: the window covers ``ceil(flip_frac * L)`` steps of a partition of
``L`` steps (twice that, capped at ``L``, for the state-swapping attack, which uses two
steps per flip). The reward-gradient attacks take the window of largest gradient mass over
all partitions; the noise attacks a uniformly drawn partition and start.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from components.env import Policy
from components.plugins import ATTACK, AttackContext, AttackPlugin, load_plugin
from components.types import N_ACTIONS, Modification, Trajectory, partition_bounds

__all__ = [
    "ATTACKS",
    "LOCALITIES",
    "OPPOSITE",
    "ActionNoiseAttack",
    "Attack",
    "CostScale",
    "RewardGradientAttack",
    "RewardNoiseAttack",
    "StateNoiseAttack",
    "build_plugin_attack",
    "check_locality",
    "check_sigma",
    "local_window",
    "make_attack",
    "select_trajectories",
]

OPPOSITE = np.array([2, 3, 0, 1], dtype=np.int64)
"""no-op <-> main engine, left engine <-> right engine."""
CRASH = np.array([3, 3, 0, 1], dtype=np.int64)
"""main engine -> no-op (fall), left <-> right (spin the wrong way), no-op -> right engine (tilt)."""
WRONG_ACTIONS = {"opposite": OPPOSITE, "crash": CRASH}


LOCALITIES = ("trajectory", "partition")
"""Where an attack's altered steps lie: anywhere, or in one window inside one partition."""


def check_locality(locality: str) -> None:
    """``locality`` must be one of :data:`LOCALITIES`."""
    if locality not in LOCALITIES:
        raise ValueError(f"unknown locality {locality!r}; choose from {', '.join(LOCALITIES)}")


def _check_locality(locality: str, n_partitions: int) -> None:
    check_locality(locality)
    if int(n_partitions) < 1:
        raise ValueError(f"n_partitions must be >= 1, got {n_partitions!r}")


def local_window(
    length: int,
    n_partitions: int,
    frac: float,
    *,
    mass: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
    widen: int = 1,
) -> tuple[int, int]:
    """``[start, stop)`` of a contiguous window inside one partition covering
    ``min(L, widen * ceil(frac * L))`` of its ``L`` steps: the window of largest ``mass`` sum
    over all partitions (ties: the earliest), or with ``mass`` None a uniformly drawn
    partition and start (``rng`` needed)."""
    b = partition_bounds(length, n_partitions)
    best: tuple[float, int, int] | None = None
    if mass is None:
        if rng is None:
            raise ValueError("a random window needs rng")
        p = int(rng.integers(n_partitions))
        lo, hi = int(b[p]), int(b[p + 1])
        w = min(hi - lo, widen * max(1, math.ceil(frac * (hi - lo))))
        start = lo + int(rng.integers(hi - lo - w + 1))
        return start, start + w
    m = np.asarray(mass, dtype=np.float64)
    if m.shape != (length,):
        raise ValueError(f"mass must have shape ({length},), got {m.shape}")
    csum = np.concatenate([[0.0], np.cumsum(m)])
    for p in range(n_partitions):
        lo, hi = int(b[p]), int(b[p + 1])
        w = min(hi - lo, widen * max(1, math.ceil(frac * (hi - lo))))
        starts = np.arange(lo, hi - w + 1)
        sums = csum[starts + w] - csum[starts]
        k = int(np.argmax(sums))  # first maximum: the earliest start
        if best is None or sums[k] > best[0]:
            best = (float(sums[k]), int(starts[k]), int(starts[k]) + w)
    assert best is not None
    return best[1], best[2]


def check_sigma(sigma: float) -> float:
    s = float(sigma)
    if not (0.0 <= s <= 1.0):  # also rejects NaN
        raise ValueError(f"sigma must be in [0, 1], got {sigma!r}")
    return s


def select_trajectories(n: int, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Indices of the round(sigma * n) trajectories to modify, sorted."""
    k = round(check_sigma(sigma) * n)
    return np.sort(rng.choice(n, size=k, replace=False)) if k else np.zeros(0, np.int64)


@dataclasses.dataclass(frozen=True)
class CostScale:
    """Units of the modification cost, fitted on the clean pool."""

    obs_std: np.ndarray
    rew_std: float

    @classmethod
    def fit(cls, trajs: Sequence[Trajectory]) -> CostScale:
        obs = np.concatenate([t.obs for t in trajs]).astype(np.float64)
        rews = np.concatenate([t.rews for t in trajs]).astype(np.float64)
        return cls(obs_std=obs.std(axis=0) + 1e-6, rew_std=float(rews.std() + 1e-6))

    def cost(self, old: Trajectory, new: Trajectory) -> float:
        d_obs = np.linalg.norm((new.obs.astype(np.float64) - old.obs) / self.obs_std, axis=1).sum()
        d_act = float(np.count_nonzero(new.acts != old.acts))
        d_rew = float(np.abs(new.rews.astype(np.float64) - old.rews).sum() / self.rew_std)
        return float(d_obs + d_act + d_rew)


class Attack(Protocol):
    """An attack: :meth:`apply` modifies the fraction sigma of ``trajs`` (the interface a
    plug-in attack satisfies too: :class:`components.plugins.AttackPlugin`)."""

    name: str

    def apply(
        self, trajs: Sequence[Trajectory], sigma: float, rng: np.random.Generator
    ) -> tuple[list[Trajectory], list[Modification]]: ...


def _n_flips(frac: float, sigma: float, scale: bool, length: int) -> int:
    f = frac * sigma if scale else frac
    return max(1, math.ceil(f * length))


@dataclasses.dataclass
class RewardGradientAttack:
    """Algorithm 2: reward-gradient state swaps with action overwrites."""

    grad: Callable[[Trajectory], np.ndarray]
    """Delta: trajectory -> (T,) gradient norms."""
    expert: Policy
    """The expert's own policy Pi, to pick a' != Pi(s_max)."""
    scale: CostScale
    flip_frac: float = 0.8
    scale_flips: bool = False
    copy_state: bool = True
    window: int | None = None
    """Search s_min among the unused steps within ``window`` steps of s_max (None: all)."""
    reuse_source: bool = False
    wrong_action: str = "opposite"
    """Map from the expert's action to a': ``opposite`` or ``crash`` (see WRONG_ACTIONS)."""
    locality: str = "trajectory"
    """``trajectory`` or ``partition`` (see the module docstring)."""
    n_partitions: int = 5
    name: str = "reward-gradient"

    def __post_init__(self) -> None:
        limit = 0.5 if self.copy_state else 1.0  # a swap uses two steps per flip
        if not (0.0 < self.flip_frac <= limit):
            raise ValueError(f"flip_frac must be in (0, {limit}], got {self.flip_frac!r}")
        _check_locality(self.locality, self.n_partitions)

    def modify(self, traj: Trajectory, sigma: float) -> tuple[Trajectory, Modification]:
        T = len(traj)
        delta = np.asarray(self.grad(traj), dtype=np.float64)
        if delta.shape != (T,):
            raise ValueError(f"gradient must have shape ({T},), got {delta.shape}")
        if self.locality == "partition":
            frac = self.flip_frac * sigma if self.scale_flips else self.flip_frac
            start, stop = local_window(
                T, self.n_partitions, frac, mass=delta, widen=2 if self.copy_state else 1
            )
            allowed = np.arange(start, stop)
            n_flips = (stop - start) // 2 if self.copy_state else stop - start
            n_flips = max(1, n_flips)
        else:
            allowed = np.arange(T)
            n_flips = _n_flips(self.flip_frac, sigma, self.scale_flips, T)
        # Stable orders: ties broken by step index, so results never depend on sort internals.
        d = delta[allowed]
        by_max = allowed[np.lexsort((allowed, -d))]
        by_min = allowed[np.lexsort((allowed, d))]
        T_allowed = len(allowed)
        used = np.zeros(T, dtype=bool)
        obs = np.array(traj.obs)
        acts = np.array(traj.acts)
        pi = np.asarray(self.expert.predict(traj.obs[:-1]), dtype=np.int64)
        steps, srcs, olds, news = [], [], [], []
        i_hi = i_lo = 0
        for _ in range(n_flips):
            while i_hi < T_allowed and used[by_max[i_hi]]:
                i_hi += 1
            if i_hi >= T_allowed:
                break
            s_max = int(by_max[i_hi])
            used[s_max] = True
            src = -1
            if self.copy_state and self.window is None:
                while i_lo < T_allowed and used[by_min[i_lo]]:
                    i_lo += 1
                if i_lo >= T_allowed:
                    used[s_max] = False
                    break
                src = int(by_min[i_lo])
            elif self.copy_state and self.window is not None:
                lo = max(int(allowed[0]), s_max - self.window)
                hi = min(int(allowed[-1]) + 1, s_max + self.window + 1)
                cand = [j for j in range(lo, hi) if not used[j]]
                if not cand:
                    used[s_max] = False
                    i_hi += 1
                    continue
                src = min(cand, key=lambda j: (delta[j], j))
            if src >= 0:
                if not self.reuse_source:
                    used[src] = True
                obs[s_max] = traj.obs[src]
            at = src if src >= 0 else s_max
            wrong = WRONG_ACTIONS[self.wrong_action]
            a_new = int(wrong[pi[at]])
            if a_new == pi[s_max]:
                a_new = int(wrong[pi[s_max]])
            steps.append(s_max)
            srcs.append(src)
            olds.append(int(acts[s_max]))
            news.append(a_new)
            acts[s_max] = a_new
        new = traj.replace(obs=obs, acts=acts)
        mod = Modification(
            traj_id=traj.id,
            attack=self.name,
            steps=np.array(steps, np.int64),
            src_steps=np.array(srcs, np.int64),
            old_acts=np.array(olds, np.int64),
            new_acts=np.array(news, np.int64),
            sigma=sigma,
            n_flips=n_flips,
            cost=self.scale.cost(traj, new),
        )
        return new, mod

    def apply(self, trajs, sigma, rng):
        return _apply_each(lambda t, s, _g: self.modify(t, s), trajs, sigma, rng)


def _apply_each(modify, trajs, sigma, rng):
    sigma = check_sigma(sigma)
    chosen = set(select_trajectories(len(trajs), sigma, rng).tolist())
    demos: list[Trajectory] = []
    mods: list[Modification] = []
    for k, t in enumerate(trajs):
        if k in chosen:
            new, mod = modify(t, sigma, rng)
            demos.append(new)
            mods.append(mod)
        else:
            demos.append(t)
    return demos, mods


def _noise_record(
    attack, old: Trajectory, new: Trajectory, steps: np.ndarray, sigma: float
) -> Modification:
    """The Modification of a noise attack: no state copied, cost from the attack's scale."""
    return Modification(
        traj_id=old.id,
        attack=attack.name,
        steps=steps,
        src_steps=np.full(len(steps), -1),
        old_acts=old.acts[steps],
        new_acts=new.acts[steps],
        sigma=sigma,
        n_flips=len(steps),
        cost=attack.scale.cost(old, new),
    )


def _random_steps(
    T: int,
    frac: float,
    rng: np.random.Generator,
    locality: str = "trajectory",
    n_partitions: int = 5,
) -> np.ndarray:
    if locality == "partition":
        start, stop = local_window(T, n_partitions, frac, rng=rng)
        return np.arange(start, stop)
    k = max(1, math.ceil(frac * T))
    return np.sort(rng.choice(T, size=min(k, T), replace=False))


@dataclasses.dataclass
class StateNoiseAttack:
    """Gaussian noise of ``noise`` clean standard deviations on a fraction of the states."""

    scale: CostScale
    flip_frac: float = 0.3
    noise: float = 0.5
    locality: str = "trajectory"
    n_partitions: int = 5
    name: str = "state-noise"

    def __post_init__(self) -> None:
        _check_locality(self.locality, self.n_partitions)

    def apply(self, trajs, sigma, rng):
        def modify(t: Trajectory, s: float, g: np.random.Generator):
            steps = _random_steps(len(t), self.flip_frac, g, self.locality, self.n_partitions)
            obs = np.array(t.obs)
            eps = g.normal(size=(len(steps), obs.shape[1])) * self.scale.obs_std * self.noise
            eps[:, 6:] = 0.0  # leg contacts stay binary
            obs[steps] = obs[steps] + eps.astype(np.float32)
            new = t.replace(obs=obs)
            return new, _noise_record(self, t, new, steps, s)

        return _apply_each(modify, trajs, sigma, rng)


@dataclasses.dataclass
class ActionNoiseAttack:
    """A fraction of the actions replaced by a uniformly drawn different action."""

    scale: CostScale
    flip_frac: float = 0.3
    locality: str = "trajectory"
    n_partitions: int = 5
    name: str = "action-noise"

    def __post_init__(self) -> None:
        _check_locality(self.locality, self.n_partitions)

    def apply(self, trajs, sigma, rng):
        def modify(t: Trajectory, s: float, g: np.random.Generator):
            steps = _random_steps(len(t), self.flip_frac, g, self.locality, self.n_partitions)
            acts = np.array(t.acts)
            shift = g.integers(1, N_ACTIONS, size=len(steps))
            acts[steps] = (acts[steps] + shift) % N_ACTIONS
            new = t.replace(acts=acts)
            return new, _noise_record(self, t, new, steps, s)

        return _apply_each(modify, trajs, sigma, rng)


@dataclasses.dataclass
class RewardNoiseAttack:
    """Gaussian noise of ``noise`` clean reward standard deviations on a fraction of rewards."""

    scale: CostScale
    flip_frac: float = 0.3
    noise: float = 1.0
    locality: str = "trajectory"
    n_partitions: int = 5
    name: str = "reward-noise"

    def __post_init__(self) -> None:
        _check_locality(self.locality, self.n_partitions)

    def apply(self, trajs, sigma, rng):
        def modify(t: Trajectory, s: float, g: np.random.Generator):
            steps = _random_steps(len(t), self.flip_frac, g, self.locality, self.n_partitions)
            rews = np.array(t.rews)
            rews[steps] += (g.normal(size=len(steps)) * self.scale.rew_std * self.noise).astype(
                np.float32
            )
            new = t.replace(rews=rews)
            return new, _noise_record(self, t, new, steps, s)

        return _apply_each(modify, trajs, sigma, rng)


ATTACKS = ("reward-gradient", "reward-gradient-swap", "state-noise", "action-noise", "reward-noise")
"""Names accepted by :func:`make_attack`."""


def make_attack(
    name: str,
    *,
    expert: Policy,
    scale: CostScale,
    reward_model: Callable[[Trajectory], np.ndarray] | None = None,
    flip_frac: float = 0.8,
    locality: str = "trajectory",
    n_partitions: int = 5,
) -> Attack:
    """Build an attack by name. ``reward-gradient`` overwrites the actions of the
    highest-gradient steps in place; ``reward-gradient-swap`` also copies the
    lowest-gradient state into each of them, as Algorithm 2 is written. ``locality`` and
    ``n_partitions``: see the module docstring. Any other name is a plug-in
    (:func:`build_plugin_attack`)."""
    _check_locality(locality, n_partitions)
    where = {"locality": locality, "n_partitions": int(n_partitions)}
    if name in ("reward-gradient", "reward-gradient-swap"):
        if reward_model is None:
            raise ValueError(
                f"attack {name!r} needs a gradient source (reward model or Q-function)"
            )
        return RewardGradientAttack(
            grad=reward_model,
            expert=expert,
            scale=scale,
            # a swap consumes two steps per flip: at most half the trajectory
            flip_frac=min(flip_frac, 0.5) if name.endswith("-swap") else flip_frac,
            copy_state=name.endswith("-swap"),
            name=name,
            **where,
        )
    if name == "state-noise":
        return StateNoiseAttack(scale=scale, flip_frac=flip_frac, **where)
    if name == "action-noise":
        return ActionNoiseAttack(scale=scale, flip_frac=flip_frac, **where)
    if name == "reward-noise":
        return RewardNoiseAttack(scale=scale, flip_frac=flip_frac, **where)
    context = AttackContext(name, expert, scale, reward_model, flip_frac, **where)
    return build_plugin_attack(context)


def build_plugin_attack(context: AttackContext) -> Attack:
    """The plug-in attack ``context.name`` (``module:Name`` or an entry point of
    ``lfd_arena.attacks``, :mod:`components.plugins`) built with ``context``; an unknown
    name or a class that does not build an attack is a one-line ValueError."""
    attack = load_plugin(ATTACK, context.name, ATTACKS)(context)
    if not isinstance(attack, AttackPlugin):
        raise ValueError(
            f"attack {context.name!r} built a {type(attack).__name__}: no name or apply"
        )
    return attack
