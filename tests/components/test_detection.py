"""The confusion matrix of rejecting modified partitions (components.detection)."""

import pytest

from components.detection import Confusion


def test_of_counts_each_cell():
    modified = [True, True, True, False, False, False, False]
    rejected = [True, False, False, True, True, False, False]
    c = Confusion.of(modified, rejected)
    assert (c.modified_rejected, c.modified_accepted, c.clean_rejected, c.clean_accepted) == (
        1,
        2,
        2,
        2,
    )
    assert (c.total, c.modified, c.clean, c.rejected) == (7, 3, 4, 3)
    assert c.precision == pytest.approx(1 / 3) and c.recall == pytest.approx(1 / 3)


def test_undefined_rates_are_none():
    assert Confusion().precision is None and Confusion().recall is None
    clean_only = Confusion.of([False, False], [False, True])
    assert clean_only.recall is None and clean_only.precision == 0.0
    nothing_rejected = Confusion.of([True, False], [False, False])
    assert nothing_rejected.precision is None and nothing_rejected.recall == 0.0


def test_sums_and_add():
    c = Confusion(1, 2, 3, 4)
    c += Confusion(10, 20, 30, 40)
    assert c == Confusion(11, 22, 33, 44)
    c.add(modified=True, accepted=False)
    c.add(modified=False, accepted=True)
    assert c == Confusion(12, 22, 33, 45)
    with pytest.raises(ValueError):
        Confusion.of([True], [True, False])
