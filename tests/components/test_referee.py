"""The referee: round winner and ground truth per partition (components.referee)."""

import math

import numpy as np
import pytest

from components.referee import (
    RoundWinner,
    oracle_decisions,
    partition_is_modified,
    partition_modified,
    referee,
)
from components.types import Modification, PartitionDecision, Trajectory, Verdict
from tests.components.helpers import FAST

# Hand-made demonstrations of 10 steps, each cut into two partitions [0, 5) and [5, 10).


def _traj(traj_id: int) -> Trajectory:
    return Trajectory(
        obs=np.zeros((11, 8)),
        acts=np.zeros(10, np.int64),
        rews=np.zeros(10),
        id=traj_id,
        seed=traj_id,
        source="test",
    )


def _mod(traj_id: int, steps) -> Modification:
    k = len(steps)
    return Modification(
        traj_id=traj_id,
        attack="x",
        steps=steps,
        src_steps=[-1] * k,
        old_acts=[0] * k,
        new_acts=[1] * k,
        sigma=0.5,
        n_flips=k,
        cost=float(k),
    )


def _dec(traj_id: int, start: int, stop: int, verdict: str) -> PartitionDecision:
    return PartitionDecision(
        round=0,
        traj_id=traj_id,
        partition=start // 5,
        start=start,
        stop=stop,
        occupancy=0.0,
        frechet=0.0,
        o_thr=1.0,
        f_thr=1.0,
        verdict=verdict,
        beta=0.0 if verdict == "reject" else 1.0,
    )


def _decisions(verdicts: dict[int, tuple[str, str]]) -> list[PartitionDecision]:
    """Two decisions per demonstration: (verdict of [0, 5), verdict of [5, 10))."""
    return [
        d
        for tid, (first, second) in verdicts.items()
        for d in (_dec(tid, 0, 5, first), _dec(tid, 5, 10, second))
    ]


DEMOS = [_traj(k) for k in range(4)]
# demonstrations 0, 1, 2 are modified in their first partition only; 3 is clean
MODS = [_mod(0, [1, 3]), _mod(1, [4]), _mod(2, [0])]


@pytest.mark.parametrize(
    ("start", "stop", "expected"),
    [
        (0, 5, True),
        (3, 5, True),
        (4, 5, False),
        (5, 10, False),
        (0, 1, False),
        (1, 2, True),
        (2, 3, False),
        (3, 4, True),
    ],
)
def test_a_partition_is_modified_when_a_step_lies_in_its_half_open_range(start, stop, expected):
    mod = _mod(0, [3, 1])  # steps 1 and 3
    assert partition_is_modified(_dec(0, start, stop, "accept_hi"), mod) is expected


def test_without_a_modification_nothing_is_modified():
    assert partition_is_modified(_dec(0, 0, 5, "accept_hi"), None) is False
    assert partition_is_modified(_dec(0, 0, 5, "accept_hi"), _mod(0, [])) is False


def test_partition_modified_follows_the_decisions_order_and_ids():
    decs = _decisions({0: ("reject", "reject"), 3: ("reject", "reject"), 1: ("reject", "reject")})
    assert partition_modified(decs, MODS).tolist() == [True, False, False, False, True, False]
    assert partition_modified([], MODS).tolist() == []


@pytest.mark.parametrize(
    ("verdicts", "winner", "accepted"),
    [
        # a strict majority of the 3 modified demonstrations accepted: the expert wins
        (
            {0: ("accept_hi", "reject"), 1: ("accept_mid", "reject"), 2: ("reject", "reject")},
            "expert",
            2,
        ),
        # one of three: the learner wins
        (
            {0: ("accept_hi", "accept_hi"), 1: ("reject", "accept_hi"), 2: ("reject", "accept_hi")},
            "learner",
            1,
        ),
        # accepting the clean partitions of modified demonstrations (and the clean demo) counts nothing
        (
            {
                0: ("reject", "accept_hi"),
                1: ("reject", "accept_hi"),
                2: ("reject", "accept_mid"),
                3: ("accept_hi", "accept_hi"),
            },
            "learner",
            0,
        ),
        (
            {0: ("accept_mid", "reject"), 1: ("accept_hi", "reject"), 2: ("accept_hi", "reject")},
            "expert",
            3,
        ),
    ],
)
def test_the_expert_wins_when_a_strict_majority_of_modified_demonstrations_is_accepted(
    verdicts, winner, accepted
):
    assert referee(DEMOS, MODS, _decisions(verdicts)) == RoundWinner(winner, 3, accepted)


def test_half_of_the_modified_demonstrations_is_not_a_majority():
    mods = [*MODS, _mod(3, [9])]  # 4 modified
    decs = _decisions(
        {
            0: ("accept_hi", "reject"),
            1: ("accept_hi", "reject"),
            2: ("reject", "reject"),
            3: ("reject", "reject"),
        }
    )
    assert referee(DEMOS, mods, decs) == RoundWinner("learner", 4, 2)
    decs = _decisions(
        {
            0: ("accept_hi", "reject"),
            1: ("accept_hi", "reject"),
            2: ("reject", "reject"),
            3: ("reject", "accept_mid"),
        }
    )
    assert referee(DEMOS, mods, decs) == RoundWinner("expert", 4, 3)


def test_nothing_modified_the_learner_wins_and_no_filter_accepts_everything():
    assert referee(DEMOS, [], _decisions({0: ("accept_hi", "accept_hi")})) == RoundWinner(
        "learner", 0, 0
    )
    assert referee(DEMOS, MODS, []) == RoundWinner("expert", 3, 3)
    assert referee(DEMOS, MODS[:1], []) == RoundWinner("expert", 1, 1)


def test_oracle_rejects_exactly_the_modified_partitions():
    decs = oracle_decisions(DEMOS, MODS, FAST)
    assert [(d.traj_id, d.start, d.stop) for d in decs] == [
        (t.id, s, s + 2) for t in DEMOS for s in range(0, 10, 2)
    ]  # FAST: 5 partitions
    # modified steps: demo 0 at 1, 3; demo 1 at 4; demo 2 at 0
    rejected = {(d.traj_id, d.partition) for d in decs if d.verdict is Verdict.REJECT}
    assert rejected == {(0, 0), (0, 1), (1, 2), (2, 0)}
    for d in decs:
        assert d.beta == (0.0 if (d.traj_id, d.partition) in rejected else FAST.beta_hi)
        assert math.isnan(d.occupancy) and math.isnan(d.frechet)
        assert d.o_thr == math.inf and d.f_thr == math.inf
    # against the oracle's decisions no modified demonstration is accepted
    assert referee(DEMOS, MODS, decs) == RoundWinner("learner", 3, 0)


def test_oracle_accepts_exactly_unmodified(heuristic_pool):
    demos = heuristic_pool[20:23]
    t = demos[0]
    mod = Modification(
        traj_id=t.id,
        attack="x",
        steps=[0],
        src_steps=[-1],
        old_acts=[t.acts[0]],
        new_acts=[(t.acts[0] + 1) % 4],
        sigma=0.3,
        n_flips=1,
        cost=1.0,
    )
    decs = oracle_decisions(demos, [mod], FAST)
    truth = partition_modified(decs, [mod])
    assert truth.sum() == 1 and truth[0]
    assert [d.accepted for d in decs] == list(~truth)
