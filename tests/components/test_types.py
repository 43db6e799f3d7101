import dataclasses

import numpy as np
import pytest

from components.types import (
    EvalStats,
    Modification,
    PartitionDecision,
    RoundOutcome,
    Trajectory,
    Verdict,
    partition_bounds,
)


def make_traj(T=5, **kw):
    base = dict(
        obs=np.zeros((T + 1, 8)),
        acts=np.zeros(T, int),
        rews=np.ones(T),
        id=3,
        seed=7,
        source="heuristic",
    )
    base.update(kw)
    return Trajectory(**base)


def test_trajectory_converts_and_freezes():
    t = make_traj()
    assert t.obs.dtype == np.float32 and t.acts.dtype == np.int64 and t.rews.dtype == np.float32
    with pytest.raises(ValueError):
        t.obs[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.id = 4  # type: ignore[misc]
    assert len(t) == 5 and t.ret == pytest.approx(5.0)


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(obs=np.zeros((5, 8))), "one more observation"),
        (dict(obs=np.zeros((6, 7))), "8 columns"),
        (dict(rews=np.ones(4)), "one reward per action"),
        (dict(acts=np.array([0, 1, 2, 3, 4])), "actions must be in"),
        (dict(obs=np.zeros(6)), "2 dimension"),
    ],
)
def test_trajectory_shape_checks(kw, msg):
    with pytest.raises(ValueError, match=msg):
        make_traj(**kw)


def test_record_equality_is_bit_exact():
    a = make_traj()
    b = make_traj()
    assert a == b
    obs = np.zeros((6, 8))
    obs[2, 3] = 1e-7
    assert a != make_traj(obs=obs)
    assert a != make_traj(id=4)


def test_input_array_not_aliased():
    obs = np.zeros((6, 8), np.float32)
    t = make_traj(obs=obs)
    obs[0, 0] = 5
    assert t.obs[0, 0] == 0


def test_modification_checks():
    m = Modification(
        traj_id=1,
        attack="x",
        steps=[3, 1],
        src_steps=[-1, 0],
        old_acts=[0, 1],
        new_acts=[2, 3],
        sigma=0.5,
        n_flips=2,
        cost=2.0,
    )
    assert m.n_steps == 2
    with pytest.raises(ValueError, match="distinct"):
        dataclasses.replace(m, steps=[1, 1])
    with pytest.raises(ValueError, match="sigma"):
        dataclasses.replace(m, sigma=float("nan"))
    with pytest.raises(ValueError, match="length"):
        dataclasses.replace(m, new_acts=[1])


def test_modification_steps_in_a_half_open_range():
    m = Modification(
        traj_id=1,
        attack="x",
        steps=[9, 0, 4, 5],
        src_steps=[-1] * 4,
        old_acts=[0] * 4,
        new_acts=[1] * 4,
        sigma=0.5,
        n_flips=4,
        cost=1.0,
    )
    got = m.steps_in(4, 9)  # stop excluded, start included, sorted
    assert got.dtype == np.int64 and got.tolist() == [4, 5]
    assert m.steps_in(0, 10).tolist() == [0, 4, 5, 9]
    assert m.steps_in(6, 9).tolist() == [] and m.steps_in(9, 9).tolist() == []


def test_partition_decision_and_round_outcome():
    d = PartitionDecision(
        round=1,
        traj_id=2,
        partition=0,
        start=0,
        stop=10,
        occupancy=0.1,
        frechet=0.2,
        o_thr=0.3,
        f_thr=0.4,
        verdict="accept_mid",
        beta=0.5,
    )
    assert d.verdict is Verdict.ACCEPT_MID and d.accepted
    with pytest.raises(ValueError):
        dataclasses.replace(d, verdict="maybe")
    with pytest.raises(ValueError):
        RoundOutcome(
            match="m",
            round=0,
            sigma=0.1,
            o_thr=1,
            f_thr=1,
            n_demos=1,
            n_modified=0,
            n_modified_accepted=0,
            winner="nobody",
            mean_reward=0.0,
        )


def test_eval_stats_match_numpy():
    r = np.array([1.0, 2.0, 3.0, 10.0])
    st = EvalStats.from_returns(r, [1, 2, 3, 4], [5, 5, 5, 5])
    assert st.mean == pytest.approx(4.0) and st.median == pytest.approx(2.5)
    assert st.std == pytest.approx(np.std(r)) and st.max == 10 and st.min == 1
    assert st.ci95[0] <= st.mean <= st.ci95[1]
    assert st.episodes == 4


@pytest.mark.parametrize("length, n", [(10, 1), (10, 3), (250, 5), (7, 7)])
def test_partition_bounds_are_equal_and_cover(length, n):
    b = partition_bounds(length, n)
    assert b[0] == 0 and b[-1] == length and len(b) == n + 1
    sizes = np.diff(b)
    assert sizes.min() >= 1 and sizes.max() - sizes.min() <= 1


@pytest.mark.parametrize("length, n", [(5, 6), (5, 0)])
def test_partition_bounds_errors(length, n):
    with pytest.raises(ValueError):
        partition_bounds(length, n)
