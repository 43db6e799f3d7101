"""A recording is readable with the plain ``mcap`` package and the schemas in the file only."""

from __future__ import annotations

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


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
            assert ch.metadata["schema_version"] == "1"
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(decoded) == len(run.written)
    for (schema, channel, message, msg), (topic, record, ctx) in zip(
        decoded, run.written, strict=True
    ):
        assert channel.topic == topic
        assert msg.schema_version == 1
        if schema.name == "lfd_arena.Trajectory":
            obs = np.frombuffer(msg.obs_f32, dtype="<f4").reshape(msg.n_steps + 1, 8)
            assert obs.tobytes() == record.obs.tobytes()
            assert np.array_equal(np.frombuffer(msg.acts_u8, dtype=np.uint8), record.acts)
            assert np.frombuffer(msg.rews_f32, dtype="<f4").tobytes() == record.rews.tobytes()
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
            assert np.frombuffer(msg.x_f32, dtype="<f4").tobytes() == record.x.tobytes()
        elif schema.name == "lfd_arena.MatchEvent":
            assert (msg.event, msg.expert, msg.seed) == (record.event, record.expert, record.seed)
        assert message.sequence > 0 and message.log_time > 0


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
