"""A recording is readable with the plain ``mcap`` package and the schemas in the file only."""

from __future__ import annotations

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from recordings.schema import SCHEMA_VERSION


def _floats(raw, coded, cols):
    """A float32 field, raw or delta-coded, undone without the recordings package."""
    if not coded:
        return np.frombuffer(raw, "<f4").reshape(-1, cols)
    planes = np.frombuffer(coded, np.uint8).reshape(cols, 4, -1).transpose(0, 2, 1)
    diffs = np.ascontiguousarray(planes).view("<u4")[..., 0]
    return np.cumsum(diffs, axis=1, dtype=np.uint32).T.copy().view("<f4")


def _arrays(msg, clean):
    """A Trajectory message's arrays, a reference resolved against ``clean`` (the
    ``/pool/clean`` arrays met so far), as ``recordings/README.md`` shows."""
    if msg.ref:
        obs, acts, rews = (a.copy() for a in clean[(msg.ref_match, msg.id)])
        obs[list(msg.obs_rows)] = np.frombuffer(msg.obs_rows_f32, "<f4").reshape(-1, 8)
        acts[list(msg.act_steps)] = np.frombuffer(msg.act_steps_u8, np.uint8)
        rews[list(msg.rew_steps)] = np.frombuffer(msg.rew_steps_f32, "<f4")
        return obs, acts, rews
    obs = _floats(msg.obs_f32, msg.obs_delta_f32, 8)
    assert obs.shape == (msg.n_steps + 1, 8)
    return obs, np.frombuffer(msg.acts_u8, dtype=np.uint8), np.frombuffer(msg.rews_f32, "<f4")


def test_plain_mcap_reader_with_embedded_schemas(sample_run):
    run = sample_run()
    with open(run.path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(run.written)
        names = {s.name for s in summary.schemas.values()}
        assert names == {
            "lfd_arena.Trajectory", "lfd_arena.Modification", "lfd_arena.PartitionDecision",
            "lfd_arena.RoundOutcome", "lfd_arena.EvalEpisode", "lfd_arena.EvalStats",
            "lfd_arena.MatchEvent",
        }  # fmt: skip
        assert all(s.encoding == "protobuf" for s in summary.schemas.values())
        for ch in summary.channels.values():
            assert ch.message_encoding == "protobuf"
            assert ch.metadata["schema_version"] == str(SCHEMA_VERSION)
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(decoded) == len(run.written)
    clean = {}
    refs = 0
    for (schema, channel, message, msg), (topic, record, ctx) in zip(
        decoded, run.written, strict=True
    ):
        assert channel.topic == topic
        assert msg.schema_version == SCHEMA_VERSION
        if schema.name == "lfd_arena.Trajectory":
            obs, acts, rews = _arrays(msg, clean)
            refs += bool(msg.ref)
            if topic == "/pool/clean":
                clean.setdefault((msg.match, msg.id), (obs, acts, rews))
            assert obs.tobytes() == record.obs.tobytes()
            assert np.array_equal(acts, record.acts)
            assert rews.tobytes() == record.rews.tobytes()
            assert (msg.id, msg.role, msg.match) == (record.id, ctx["role"], ctx["match"])
            assert msg.ret == record.ret
        elif schema.name == "lfd_arena.Modification":
            assert list(msg.steps) == record.steps.tolist()
            assert list(msg.src_steps) == record.src_steps.tolist()
            assert (msg.match, msg.round) == (ctx["match"], ctx["round"])
        elif schema.name == "lfd_arena.PartitionDecision":
            assert (msg.verdict, msg.beta, msg.start, msg.stop) == (
                record.verdict.value, record.beta, record.start, record.stop,
            )  # fmt: skip
        elif schema.name == "lfd_arena.EvalEpisode":
            assert _floats(msg.x_f32, msg.x_delta_f32, 1).tobytes() == record.x.tobytes()
            assert _floats(msg.y_f32, msg.y_delta_f32, 1).tobytes() == record.y.tobytes()
            assert not (msg.x_f32 or msg.y_f32)  # version 2 writes paths delta-coded
        elif schema.name == "lfd_arena.MatchEvent":
            assert (msg.event, msg.expert, msg.seed) == (record.event, record.expert, record.seed)
        assert message.sequence > 0 and message.log_time > 0
    assert refs == len(run.on("/demos"))  # every demo of the sample refers to the pool
    assert not any(m.obs_f32 for _, _, _, m in decoded if m.DESCRIPTOR.name == "Trajectory")


def test_schema_is_a_self_contained_file_descriptor_set(sample_run):
    """Build the classes by hand, in a fresh pool, from nothing but the schema bytes."""
    run = sample_run(matches=("m0",), rounds=1)
    with open(run.path, "rb") as f:
        reader = make_reader(f)
        n = 0
        for schema, _channel, message in reader.iter_messages(topics=["/rounds"]):
            fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
            pool = descriptor_pool.DescriptorPool()
            for fd in fds.file:
                assert not fd.dependency
                pool.Add(fd)
            cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            msg = cls.FromString(message.data)
            assert msg.winner in ("expert", "learner") and msg.match == "m0"
            n += 1
    assert n == 1
