"""Detection quality of the filter: the confusion matrix of rejecting modified partitions.

A partition is *modified* when it holds a step of the ground-truth modification of its
demonstration (:meth:`components.types.Modification.steps_in`). A rejection is the
positive prediction: precision = modified-and-rejected / rejected, recall =
modified-and-rejected / modified; either is ``None`` when its denominator is 0.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

import numpy as np

__all__ = ["Confusion", "auc"]


def auc(clean: Iterable[float], modified: Iterable[float]) -> float:
    """Area under the ROC curve of a score that should be higher on modified partitions:
    the probability that a modified partition scores above a clean one, ties counting
    half (the Mann-Whitney statistic). NaN when either group is empty."""
    c = np.asarray(list(clean), np.float64)
    m = np.asarray(list(modified), np.float64)
    if len(c) == 0 or len(m) == 0:
        return float("nan")
    c = np.sort(c)
    below = np.searchsorted(c, m, side="left")  # clean scores under each modified one
    tied = np.searchsorted(c, m, side="right") - below
    return float((below + 0.5 * tied).sum() / (len(m) * len(c)))


@dataclasses.dataclass
class Confusion:
    """Partitions by ground truth (modified/clean) and verdict (rejected/accepted)."""

    modified_rejected: int = 0
    modified_accepted: int = 0
    clean_rejected: int = 0
    clean_accepted: int = 0

    @classmethod
    def of(cls, modified: Iterable[bool], rejected: Iterable[bool]) -> Confusion:
        """The matrix of partitions given, each as (modified?, rejected?)."""
        c = cls()
        for m, r in zip(modified, rejected, strict=True):
            c.add(bool(m), not r)
        return c

    def add(self, modified: bool, accepted: bool) -> None:
        name = f"{'modified' if modified else 'clean'}_{'accepted' if accepted else 'rejected'}"
        setattr(self, name, getattr(self, name) + 1)

    def __iadd__(self, other: Confusion) -> Confusion:
        for f in dataclasses.fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))
        return self

    @property
    def total(self) -> int:
        return self.modified + self.clean

    @property
    def modified(self) -> int:
        return self.modified_rejected + self.modified_accepted

    @property
    def clean(self) -> int:
        return self.clean_rejected + self.clean_accepted

    @property
    def rejected(self) -> int:
        return self.modified_rejected + self.clean_rejected

    @property
    def precision(self) -> float | None:
        """Of the rejected partitions, the fraction that were modified (None: none rejected)."""
        return self.modified_rejected / self.rejected if self.rejected else None

    @property
    def recall(self) -> float | None:
        """Of the modified partitions, the fraction rejected (None: none modified)."""
        return self.modified_rejected / self.modified if self.modified else None
