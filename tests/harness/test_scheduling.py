"""The driver's choice of the next match for a free slot (``harness.tournament.run.next_for_slot``):
a slot whose actors already built some seeds' pools and fresh learners takes the first
waiting match of one of those seeds, else the queue's first; matches that need no actors
(only a final evaluation left) are never chosen by affinity."""

from __future__ import annotations

from types import SimpleNamespace

from harness.tournament.run import next_for_slot


def _queue(*specs):
    return [SimpleNamespace(seed=s, needs_actors=n) for s, n in specs]


def test_a_slot_takes_the_first_match_of_a_seed_it_holds():
    q = _queue((0, True), (1, True), (2, True), (1, True))
    assert next_for_slot(q, {1}) == 1
    assert next_for_slot(q, {2, 1}) == 1  # the first in queue order, not the first seed held
    assert next_for_slot(q, {2}) == 2


def test_without_a_held_seed_in_the_queue_it_takes_the_first():
    q = _queue((0, True), (1, True))
    assert next_for_slot(q, set()) == 0
    assert next_for_slot(q, {5}) == 0


def test_a_match_that_needs_no_actors_is_not_taken_for_its_seed():
    q = _queue((0, True), (3, False), (3, True))
    assert next_for_slot(q, {3}) == 2
