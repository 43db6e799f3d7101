"""Format version 2's references (``recordings/delta.py``) and delta-coded arrays
(``recordings/arrays.py``): a trajectory written again, or a demonstration that is a pool
trajectory with some rows changed, reads back bit for bit; what a reference needs is
checked when it is written and when it is read."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter

from harness.cli import main
from recordings import RecordingError, RecordingWriter, open_recording
from recordings.arrays import pack_columns, unpack_columns
from recordings.codec import encode_trajectory
from recordings.convert import copy_entry
from recordings.delta import delta_of
from recordings.schema import message_class
from tests.recordings.factories import make_traj

_TRAJ = message_class("Trajectory")


def _raw(path, topic):
    """The raw Trajectory messages of ``topic``, in file order."""
    with open(path, "rb") as f:
        return [
            _TRAJ.FromString(m.data)
            for _, _, m in make_reader(f).iter_messages(topics=[topic], log_time_order=False)
        ]


def _same(a, b) -> bool:
    return (
        (a.id, a.seed, a.source, a.terminated) == (b.id, b.seed, b.source, b.terminated)
        and a.obs.tobytes() == b.obs.tobytes()
        and np.array_equal(a.acts, b.acts)
        and a.rews.tobytes() == b.rews.tobytes()
    )


@pytest.fixture
def pool():
    rng = np.random.default_rng(3)
    trajs = [make_traj(rng, i, steps=60) for i in range(4)]
    odd = trajs[1].obs.copy()
    odd[0, 0], odd[1, 1], odd[2, 2] = np.nan, -0.0, np.inf  # exact bits survive
    trajs[1] = trajs[1].replace(obs=odd)
    return trajs


def _demos(pool):
    """An unmodified copy, an action overwrite, a state swap plus a changed reward, state
    noise at every step, another length, and a trajectory the pool does not hold."""
    rng = np.random.default_rng(4)
    flipped = pool[1].acts.copy()
    flipped[[3, 10, 11]] = (flipped[[3, 10, 11]] + 1) % 4
    swapped = pool[2].obs.copy()
    swapped[[5, 6]] = pool[2].obs[[40, 41]]
    rews = pool[2].rews.copy()
    rews[7] = -100.0
    noisy = pool[3].obs + rng.normal(scale=0.01, size=pool[3].obs.shape).astype(np.float32)
    return [
        pool[0],
        pool[1].replace(acts=flipped),
        pool[2].replace(obs=swapped, rews=rews),
        pool[3].replace(obs=noisy),
        make_traj(rng, 0, steps=30),
        make_traj(rng, 99, steps=60),
    ]


def test_copies_and_demonstrations_are_references_and_read_back_exactly(tmp_path, pool):
    path = tmp_path / "refs.mcap"
    demos = _demos(pool)
    with RecordingWriter(path) as w:
        for match in ("m0", "m1"):  # the second match's pool: the same trajectories
            for t in pool:
                w.write_trajectory(t, role="pool", match=match)
            for t in demos:
                w.write_demo(t, match=match, round=0)
    clean = _raw(path, "/pool/clean")
    assert [m.ref for m in clean] == [False] * 4 + [True] * 4
    assert all(m.ref_match == "m0" and not m.obs_rows for m in clean[4:])
    raw = _raw(path, "/demos")
    # copy, flips, swap, noise at every row (its actions and rewards are the original's):
    # references; another length, no original: whole
    assert [m.ref for m in raw[:6]] == [True, True, True, True, False, False]
    assert len(raw[3].obs_rows) == len(pool[3].obs) and not raw[3].act_steps
    assert list(raw[1].act_steps) == [3, 10, 11] and not raw[1].obs_rows
    assert list(raw[2].obs_rows) == [5, 6] and list(raw[2].rew_steps) == [7]
    assert raw[6].ref_match == "m1"  # the demo's own match: its pool holds the original
    assert not any(m.obs_f32 for m in clean + raw)  # whole states are delta-coded
    with open_recording(path) as rec:
        for match in ("m0", "m1"):
            assert all(map(_same, rec.trajectories(match=match), pool))
            got = list(rec.demos(match=match))
            assert len(got) == len(demos) and all(map(_same, got, demos))


def test_references_are_smaller_and_read_the_same_as_whole(tmp_path, pool):
    demos = _demos(pool)
    sizes = {}
    for compact in (True, False):
        path = tmp_path / f"{compact}.mcap"
        with RecordingWriter(path, compact=compact) as w:
            for match in ("m0", "m1", "m2"):
                for t in pool:
                    w.write_trajectory(t, match=match)
                for t in demos[:3]:
                    w.write_demo(t, match=match)
        sizes[compact] = sum(len(m.SerializeToString()) for m in _raw(path, "/demos"))
        with open_recording(path) as rec:
            assert all(map(_same, rec.demos(), demos[:3] * 3))
    assert sizes[True] * 10 < sizes[False]  # three copies of at most three changed steps


def test_delta_is_none_when_it_would_not_be_smaller(pool):
    assert delta_of(pool[0], pool[0]).n_rows == 0
    t = pool[0]
    states = t.replace(obs=t.obs + np.float32(1.0))  # every row, but actions and rewards kept
    assert delta_of(t, states).n_rows == len(t.obs)
    everything = states.replace(acts=(t.acts + 1) % 4, rews=t.rews + np.float32(1.0))
    assert delta_of(t, everything) is None  # more bytes than the trajectory itself
    assert delta_of(pool[0], make_traj(np.random.default_rng(0), 0, steps=10)) is None


def test_delta_coded_arrays_are_exact():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(50, 8)).astype(np.float32)
    a[0, 0], a[1, 1], a[2, 2], a[3, 3] = np.nan, -0.0, np.inf, np.float32(3.4e38)
    a[4, 4] = np.frombuffer(np.uint32(0x7FC00001).tobytes(), np.float32)[0]  # a NaN payload
    assert unpack_columns(pack_columns(a), 50, 8).tobytes() == a.tobytes()
    x = rng.normal(size=7).astype(np.float32)
    assert unpack_columns(pack_columns(x), 7, 1).ravel().tobytes() == x.tobytes()
    with pytest.raises(ValueError, match="do not hold"):
        unpack_columns(pack_columns(x)[:-1], 7, 1)


def _message(**fields):
    base = dict(schema_version=2, match="m", role="demo", id=0, n_steps=60, ref=True)
    base.update(ref_match="m")
    return _TRAJ(**{**base, **fields}).SerializeToString()


def _hand_written(path, pool_traj, demo_bytes) -> None:
    """A file whose /pool/clean holds ``pool_traj`` (or nothing) and whose /demos holds
    the message ``demo_bytes`` as it is."""
    from recordings.schema import file_descriptor_set

    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start(profile="", library="lfd-arena/test")
        w.add_metadata("lfd_arena.format", {"format_version": "2"})
        sid = w.register_schema(
            "lfd_arena.Trajectory", "protobuf", file_descriptor_set("Trajectory")
        )
        meta = {"schema_version": "2"}
        if pool_traj is not None:
            cid = w.register_channel("/pool/clean", "protobuf", sid, meta)
            data = encode_trajectory(pool_traj, role="pool", match="m", round=0)
            w.add_message(cid, log_time=1, data=data, publish_time=1, sequence=1)
        cid = w.register_channel("/demos", "protobuf", sid, meta)
        w.add_message(cid, log_time=2, data=demo_bytes, publish_time=2, sequence=2)
        w.finish()


@pytest.mark.parametrize(
    ("has_pool", "fields", "message"),
    [
        (False, {}, "does not hold"),
        (True, {"ref_match": "other"}, "does not hold"),
        (True, {"n_steps": 59}, "of 60 steps but has 59"),
        (True, {"act_steps": [61], "act_steps_u8": b"\x01"}, "increasing and in"),
        (True, {"act_steps": [4, 2], "act_steps_u8": b"\x01\x02"}, "increasing and in"),
        (True, {"act_steps": [4], "act_steps_u8": b"\x01\x02"}, "indices but 2 values"),
        (True, {"obs_rows": [1], "obs_rows_f32": b"\x00" * 12}, "whole rows"),
        (True, {"obs_f32": b"\x00" * 4}, "arrays of its own"),
    ],
)
def test_a_bad_reference_is_a_one_line_error(tmp_path, capsys, pool, has_pool, fields, message):
    path = tmp_path / "bad.mcap"
    _hand_written(path, pool[0] if has_pool else None, _message(**fields))
    with pytest.raises(RecordingError, match=message):
        with open_recording(path) as rec:
            list(rec.demos())
    capsys.readouterr()
    assert main(["audit", str(path), "--trajectory", "0"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err


def test_values_without_rows_are_an_error_even_in_a_copy(tmp_path, pool):
    """A reference carrying its target's fields and no row indices is an exact copy, unless
    it also carries values: those are rows of nowhere."""
    t = pool[0]
    same = {"seed": t.seed, "source": t.source, "terminated": t.terminated}
    path = tmp_path / "copy.mcap"
    _hand_written(path, t, _message(**same))
    with open_recording(path) as rec:
        assert next(rec.demos()) is not None  # the copy itself reads
    _hand_written(path, t, _message(**same, act_steps_u8=b"\x01"))
    with pytest.raises(RecordingError, match="0 action step indices but 1 values"):
        with open_recording(path) as rec:
            list(rec.demos())


def test_a_trajectory_that_could_not_be_written_is_no_target(tmp_path, pool):
    big = pool[0].replace(id=2**64)  # beyond int64: the encoder refuses it
    with RecordingWriter(tmp_path / "w.mcap") as w:
        with pytest.raises(RecordingError, match="cannot encode"):
            w.write_trajectory(big, match="m")
        assert not w.holds("m", 2**64)
        w.write_trajectory(pool[0], match="m")
        assert w.holds("m", pool[0].id)


def test_a_writer_refuses_a_reference_it_cannot_resolve(tmp_path, pool):
    with RecordingWriter(tmp_path / "w.mcap") as w:
        with pytest.raises(RecordingError, match="does not hold"):
            w.write_encoded("/demos", _message())
        t = pool[0]
        w.write_trajectory(t, match="m")
        # now it resolves (the reference carries the fields besides the arrays itself)
        w.write_encoded("/demos", _message(seed=t.seed, source=t.source, terminated=t.terminated))
    with open_recording(tmp_path / "w.mcap") as rec:
        assert _same(next(rec.demos()), pool[0])


def test_copying_a_reference_without_its_target_writes_it_whole(tmp_path, pool):
    src, dst = tmp_path / "src.mcap", tmp_path / "dst.mcap"
    demos = _demos(pool)
    with RecordingWriter(src) as w:
        for match in ("a", "b"):
            for t in pool:
                w.write_trajectory(t, match=match)
        for t in demos:
            w.write_demo(t, match="b")
    with open_recording(src) as rec, RecordingWriter(dst) as w:
        for entry, data in rec.encoded_entries():
            if entry.match == "b":  # match a's pool, which b's refers to, is not copied
                copy_entry(w, entry, data)
    assert [m.ref for m in _raw(dst, "/pool/clean")] == [False] * 4
    assert [m.ref for m in _raw(dst, "/demos")][:3] == [True] * 3
    with open_recording(dst) as rec:
        assert all(map(_same, rec.trajectories(match="b"), pool))
        assert all(map(_same, rec.demos(), demos))
