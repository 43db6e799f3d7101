"""What the tournament's configuration keeps of former versions: the values a run played
with for keys its version did not write, and the learner strategies' former names."""

from __future__ import annotations

import sys
from typing import Any

from components.strategies import RENAMED_LEARNER_STRATEGIES

__all__ = ["FORMER_DEFAULTS", "announce_renamed", "current_names"]


FORMER_DEFAULTS: dict[str, Any] = {
    "probe_episodes": 0,
    "probe_learner": "bc",
    "probe_demos": 0,
    "partition_init": "trusted",
    "demo_max_rejected": -1,
    "transitions": False,
}
"""What a run whose configuration lacks the key played: before the best response's probe,
its choice of surrogate and of the surrogate's data, the learner's pooled start, its count of rejected partitions and
its transition check existed."""


def current_names(names: Any) -> tuple[Any, list[str]]:
    """Learner strategy names with every former name replaced by its current one, and the
    former names found (for :func:`announce_renamed`); anything but a tuple or list is returned as
    it is, for the checks to refuse."""
    if not isinstance(names, tuple | list):
        return names, []
    found = list(dict.fromkeys(n for n in names if n in RENAMED_LEARNER_STRATEGIES))
    return type(names)(RENAMED_LEARNER_STRATEGIES.get(n, n) for n in names), found


def announce_renamed(renamed: list[str]) -> None:
    """One line on stderr per former learner strategy name a valid configuration used."""
    for old in renamed:
        print(
            f"lfd-arena: learner strategy {old!r} is now called "
            f"{RENAMED_LEARNER_STRATEGIES[old]!r} (Algorithm 1's learner that accepts every "
            f"partition); running it under that name",
            file=sys.stderr,
        )
