"""The typed records of one match's play in a tournament's results: each round's history
entry (:class:`RoundEntry`) and the match's summary (:class:`MatchSummary`), with their
``results.json`` form."""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = ["MatchSummary", "Probe", "RoundEntry"]

Json = dict[str, Any]


@dataclasses.dataclass(frozen=True)
class RoundEntry:
    """One round of a match's history (results.json's ``rounds``): what both strategies
    chose, the thresholds played, the referee's verdict and the round's evaluation.
    ``trusted_agreement`` / ``trusted_base``: None in a file written before they existed."""

    round: int
    sigma: float
    attack: str
    o_scale: float
    f_scale: float
    o_thr: float
    f_thr: float
    demo_thr: float
    winner: str
    n_demos: int
    n_modified: int
    n_modified_accepted: int
    accepted_fraction: float
    kept_earlier: int
    dropped_earlier: int
    trusted_agreement: float | None
    trusted_base: float | None
    mean_reward: float
    returns: tuple[float, ...]

    def to_json(self) -> Json:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for key in ("trusted_agreement", "trusted_base"):
            if out[key] is None:
                del out[key]
        out["returns"] = list(self.returns)
        return out

    @classmethod
    def from_json(cls, d: Json) -> RoundEntry:
        optional = ("trusted_agreement", "trusted_base")
        values = {
            f.name: d.get(f.name) if f.name in optional else d[f.name]
            for f in dataclasses.fields(cls)
        }
        return cls(**{**values, "returns": tuple(d["returns"])})


@dataclasses.dataclass(frozen=True)
class Probe:
    """The best-response expert's probe: its arms (sigma, attack) and each one's reward on
    the surrogate learner."""

    arms: tuple[tuple[float, str], ...]
    surrogate_reward: tuple[float, ...]

    def to_json(self) -> Json:
        return {
            "arms": [[s, a] for s, a in self.arms],
            "surrogate_reward": list(self.surrogate_reward),
        }

    @classmethod
    def from_json(cls, d: Json) -> Probe:
        return cls(tuple((s, a) for s, a in d["arms"]), tuple(d["surrogate_reward"]))


@dataclasses.dataclass(frozen=True)
class MatchSummary:
    """One match (:meth:`harness.tournament.game.Match.summary`): who played, its rounds,
    its mean reward over them, its last policy's final evaluation and the expert's win
    rate. A reference match also holds the trusted-only policy's final evaluation."""

    id: str
    expert: str
    learner: str
    seed: int
    node: str
    reference: bool
    rounds: tuple[RoundEntry, ...]
    mean_reward: float
    final_reward: float
    final_returns: tuple[float, ...]
    expert_win_rate: float
    probe: Probe | None = None
    trusted_only_final_reward: float | None = None
    trusted_only_final_returns: tuple[float, ...] | None = None

    def to_json(self) -> Json:
        out: Json = {
            "match": self.id,
            "expert": self.expert,
            "learner": self.learner,
            "seed": self.seed,
            "node": self.node,
            "reference": self.reference,
            "rounds": [r.to_json() for r in self.rounds],
            "mean_reward": self.mean_reward,
            "final_reward": self.final_reward,
            "final_returns": list(self.final_returns),
            "expert_win_rate": self.expert_win_rate,
        }
        if self.probe is not None:
            out["probe"] = self.probe.to_json()
        if self.trusted_only_final_returns is not None:
            out["trusted_only_final_reward"] = self.trusted_only_final_reward
            out["trusted_only_final_returns"] = list(self.trusted_only_final_returns)
        return out

    @classmethod
    def from_json(cls, d: Json) -> MatchSummary:
        probe, trusted = d.get("probe"), d.get("trusted_only_final_returns")
        return cls(
            id=d["match"],
            expert=d["expert"],
            learner=d["learner"],
            seed=d["seed"],
            node=d["node"],
            reference=d["reference"],
            rounds=tuple(RoundEntry.from_json(r) for r in d["rounds"]),
            mean_reward=d["mean_reward"],
            final_reward=d["final_reward"],
            final_returns=tuple(d["final_returns"]),
            expert_win_rate=d["expert_win_rate"],
            probe=None if probe is None else Probe.from_json(probe),
            trusted_only_final_reward=None if trusted is None else d["trusted_only_final_reward"],
            trusted_only_final_returns=None if trusted is None else tuple(trusted),
        )
