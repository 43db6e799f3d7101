"""A run's use of Minari datasets, checked before any actor starts: the ``minari:`` expert
(the clean pool drawn from a dataset) and the trusted dataset (T_C drawn from one) against
the run's sizes and the options a dataset cannot serve."""

from __future__ import annotations

from components.adaptive import OWN_SETS
from components.experts import MINARI_SPEC, DatasetExpert

__all__ = ["check_dataset_options"]


def check_dataset_options(
    expert: str, trusted_dataset: str, *, n_pool: int, n_trusted: int, dagger: int = 0
) -> None:
    """A one-line ValueError when the run's datasets cannot serve it: DAgger with a
    ``minari:`` expert (a dataset cannot label the learner's rollouts), or a dataset with
    fewer episodes than the pool, the attacker's own sets and T_C drawn from it (pool and
    T_C disjoint when both come from one dataset). Reading a dataset checks its spaces
    (:func:`recordings.minari.read_dataset`)."""
    pool = (
        DatasetExpert.load(expert[len(MINARI_SPEC) :]) if expert.startswith(MINARI_SPEC) else None
    )
    if pool is not None and dagger > 0:
        raise ValueError(
            f"dagger {dagger} needs an expert to label the learner's rollouts, and expert "
            f"{expert!r} is a dataset: set dagger to 0 (--dagger 0)"
        )
    name = trusted_dataset.removeprefix(MINARI_SPEC)
    same = pool is not None and (not name or name == expert[len(MINARI_SPEC) :])
    if pool is not None:
        need = max(n_pool, OWN_SETS * n_trusted) + (n_trusted if same else 0)
        if need > len(pool.episodes):
            what = "the clean pool and T_C" if same else "the clean pool"
            raise ValueError(
                f"expert {expert!r} has {len(pool.episodes)} episodes; {what} of n_pool "
                f"{n_pool} and n_trusted {n_trusted} need {need}"
            )
    if name and not same:
        trusted = DatasetExpert.load(name)
        if n_trusted > len(trusted.episodes):
            raise ValueError(
                f"trusted dataset {trusted_dataset!r} has {len(trusted.episodes)} episodes; "
                f"n_trusted is {n_trusted}"
            )
