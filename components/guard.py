"""The held-out guard: keep a filtered policy only where it is no worse than T_C's alone.

A filter that lets poison in can leave the learner below what its trusted set T_C gives
by itself. The guard measures that without the ground truth: part of T_C is held out, the
defence is fitted on the rest (its reference for the scores and its own trusted-only
policy), and both policies are scored on the held-out trajectories by how often they take
the expert's recorded action there. The filtered policy is kept when it agrees at least as
often as the trusted-only policy; otherwise the learner falls back to T_C alone.

The held-out trajectories are used for nothing else, so the check is out of sample (the
in-sample check of :func:`harness.distributed.actor_data.trusted_agreement` compares policies on the
steps they were trained on). What it costs: the check's fits see a smaller T_C; the policy
finally kept is refitted on the whole of T_C (selection, then refit).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from components.policies import stack_transitions
from components.types import PartitionDecision, Trajectory, Verdict

__all__ = ["GUARD_HOLDOUT", "GuardVerdict", "check_held_out", "reject_all", "split_trusted"]

GUARD_HOLDOUT = 2
"""T_C trajectories the guard holds out (of the default 5: the check's fits keep 3). Chosen
over 1 and 3, and the tie rule (keep when no worse) over tolerances of 0.01-0.05, on the
development seeds 0-2 (``DEVELOPMENT_SEEDS["sweep-guard"]``) by the worst case over attacks
and the number of points below T_C alone; holding out 1 kept robust at 52 of 54 points,
falling below T_C at 12 of them."""


@dataclasses.dataclass(frozen=True)
class GuardVerdict:
    """The guard's measurement on the held-out part of T_C."""

    filtered: float
    """Share of the held-out steps on which the filtered policy takes the expert's action."""
    trusted: float
    """The same for the policy of T_C alone (the part not held out)."""

    @property
    def keep(self) -> bool:
        """Keep the filtered policy: it agrees with the held-out expert at least as often."""
        return self.filtered >= self.trusted


def split_trusted(
    trusted: Sequence[Trajectory], holdout: int = GUARD_HOLDOUT
) -> tuple[list[Trajectory], list[Trajectory]]:
    """(the part the check's defence is fitted on, the held-out part): the last
    ``holdout`` trajectories are held out, at least one is kept for fitting."""
    if not (1 <= holdout < len(trusted)):
        raise ValueError(
            f"the guard holds out {holdout} of T_C's {len(trusted)} trajectories and needs "
            "at least one more to fit on"
        )
    return list(trusted[:-holdout]), list(trusted[-holdout:])


def _agreement(policy: Any, obs: np.ndarray, acts: np.ndarray) -> float:
    return float(np.mean(np.asarray(policy.predict(obs)) == acts))


def check_held_out(filtered: Any, trusted_only: Any, held: Sequence[Trajectory]) -> GuardVerdict:
    """Score ``filtered`` and ``trusted_only`` (policies with ``predict``) on the states of
    ``held`` against its recorded actions."""
    obs, acts, _ = stack_transitions(list(held))
    return GuardVerdict(_agreement(filtered, obs, acts), _agreement(trusted_only, obs, acts))


def reject_all(decisions: Sequence[PartitionDecision]) -> list[PartitionDecision]:
    """The decisions of a learner that fell back to T_C alone: every partition rejected."""
    return [dataclasses.replace(d, verdict=Verdict.REJECT, beta=0.0) for d in decisions]
