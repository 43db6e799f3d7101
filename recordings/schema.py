"""Protobuf schemas of a recording, built in Python at import time (no ``protoc``).

Each message type is one proto3 file (``lfd_arena/trajectory.proto`` defines
``lfd_arena.Trajectory``, and so on; no imports). Each MCAP schema record is named after
its message type and carries that file as a serialized
``google.protobuf.FileDescriptorSet``, so any protobuf-aware MCAP reader (the ``mcap``
package with ``mcap_protobuf``, Foxglove, Rerun) decodes a recording without our code.

Versioning: :data:`SCHEMA_VERSION` is written three times: as field 1
(``schema_version``) of every message, as ``schema_version`` in the metadata of every
channel, and as ``format_version`` in the ``lfd_arena.format`` metadata record. Schema
names do not carry the version, so viewer layouts keyed on type names survive a version
bump. Field numbers are part of the format: never renumber, only append; a change that
would make an old reader misread a file must bump :data:`SCHEMA_VERSION`.
"""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

__all__ = [
    "MESSAGE_TYPES",
    "PACKAGE",
    "READABLE_VERSIONS",
    "SCHEMA_VERSION",
    "TOPICS",
    "TOPIC_TYPES",
    "file_descriptor_set",
    "message_class",
    "proto_file",
    "schema_name",
    "supported_versions",
]

SCHEMA_VERSION = 2
"""Version of the schemas below, the one a writer writes. Version 2 added references
(:mod:`recordings.delta`): a ``Trajectory`` with ``ref`` set holds no arrays of its own."""
READABLE_VERSIONS: tuple[int, ...] = (1, 2)
"""The versions a reader decodes (a version 1 file has no references); it refuses others."""
PACKAGE = "lfd_arena"

_F = descriptor_pb2.FieldDescriptorProto
_SCALAR = {
    "uint32": _F.TYPE_UINT32,
    "int64": _F.TYPE_INT64,
    "sint64": _F.TYPE_SINT64,
    "double": _F.TYPE_DOUBLE,
    "string": _F.TYPE_STRING,
    "bool": _F.TYPE_BOOL,
    "bytes": _F.TYPE_BYTES,
}

# (field name, type, repeated). Field numbers are the 1-based positions: append only.
_COMMON = [
    ("schema_version", "uint32", False),
    ("match", "string", False),
    ("round", "int64", False),
]
_MESSAGES: dict[str, list[tuple[str, str, bool]]] = {
    "Trajectory": [
        *_COMMON,
        ("role", "string", False),
        ("id", "int64", False),
        ("seed", "int64", False),
        ("source", "string", False),
        ("terminated", "bool", False),
        ("n_steps", "uint32", False),
        ("obs_f32", "bytes", False),
        ("acts_u8", "bytes", False),
        ("rews_f32", "bytes", False),
        ("ret", "double", False),
        # format version 2: a reference to trajectory ``id`` of ``ref_match`` on /pool/clean
        ("ref", "bool", False),
        ("ref_match", "string", False),
        ("obs_rows", "sint64", True),
        ("obs_rows_f32", "bytes", False),
        ("act_steps", "sint64", True),
        ("act_steps_u8", "bytes", False),
        ("rew_steps", "sint64", True),
        ("rew_steps_f32", "bytes", False),
        ("obs_delta_f32", "bytes", False),
    ],
    "Modification": [
        *_COMMON,
        ("traj_id", "int64", False),
        ("attack", "string", False),
        ("steps", "sint64", True),
        ("src_steps", "sint64", True),
        ("old_acts", "sint64", True),
        ("new_acts", "sint64", True),
        ("sigma", "double", False),
        ("n_flips", "int64", False),
        ("cost", "double", False),
    ],
    "PartitionDecision": [
        *_COMMON,
        ("traj_id", "int64", False),
        ("partition", "int64", False),
        ("start", "int64", False),
        ("stop", "int64", False),
        ("occupancy", "double", False),
        ("frechet", "double", False),
        ("o_thr", "double", False),
        ("f_thr", "double", False),
        ("verdict", "string", False),
        ("beta", "double", False),
        ("accepted", "bool", False),
        ("learner", "string", False),
    ],
    "RoundOutcome": [
        *_COMMON,
        ("sigma", "double", False),
        ("o_thr", "double", False),
        ("f_thr", "double", False),
        ("n_demos", "int64", False),
        ("n_modified", "int64", False),
        ("n_modified_accepted", "int64", False),
        ("winner", "string", False),
        ("mean_reward", "double", False),
        ("demo_thr", "double", False),
        ("attack", "string", False),
        ("kept_earlier", "int64", False),
        ("dropped_earlier", "int64", False),
        ("trusted_agreement", "double", False),
        ("trusted_base", "double", False),
    ],
    "EvalEpisode": [
        *_COMMON,
        ("learner", "string", False),
        ("seed", "int64", False),
        ("ret", "double", False),
        ("length", "int64", False),
        ("x_f32", "bytes", False),
        ("y_f32", "bytes", False),
        # format version 2: the path as delta-coded byte planes (recordings.arrays)
        ("x_delta_f32", "bytes", False),
        ("y_delta_f32", "bytes", False),
    ],
    "EvalStats": [
        *_COMMON,
        ("learner", "string", False),
        ("returns_f64", "bytes", False),
        ("seeds", "sint64", True),
        ("lengths", "sint64", True),
        ("mean", "double", False),
        ("std", "double", False),
        ("median", "double", False),
        ("max", "double", False),
        ("min", "double", False),
        ("ci95_lo", "double", False),
        ("ci95_hi", "double", False),
    ],
    "MatchEvent": [
        *_COMMON,
        ("event", "string", False),
        ("expert", "string", False),
        ("learner", "string", False),
        ("seed", "int64", False),
        ("status", "string", False),
        ("detail", "string", False),
    ],
}

MESSAGE_TYPES: tuple[str, ...] = tuple(f"{PACKAGE}.{name}" for name in _MESSAGES)
"""Full names of every message type (= MCAP schema names)."""

TOPIC_TYPES: dict[str, str] = {
    "/pool/clean": "Trajectory",
    "/demos": "Trajectory",
    "/modifications": "Modification",
    "/decisions": "PartitionDecision",
    "/rounds": "RoundOutcome",
    "/eval/episodes": "EvalEpisode",
    "/eval/stats": "EvalStats",
    "/matches": "MatchEvent",
}
"""Topic -> short message type name."""
TOPICS: tuple[str, ...] = tuple(TOPIC_TYPES)


def _snake(name: str) -> str:
    return "".join("_" + c.lower() if c.isupper() else c for c in name).lstrip("_")


def _build_file(msg_name: str) -> descriptor_pb2.FileDescriptorProto:
    fdp = descriptor_pb2.FileDescriptorProto(
        name=proto_file(msg_name), package=PACKAGE, syntax="proto3"
    )
    msg = fdp.message_type.add(name=msg_name)
    for number, (field_name, type_name, repeated) in enumerate(_MESSAGES[msg_name], start=1):
        msg.field.add(
            name=field_name,
            number=number,
            type=_SCALAR[type_name],
            label=_F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL,
            json_name=field_name,
        )
    return fdp


def proto_file(short: str) -> str:
    """``Trajectory`` -> ``lfd_arena/trajectory.proto``."""
    return f"{PACKAGE}/{_snake(short)}.proto"


_FILES = {short: _build_file(short) for short in _MESSAGES}
_POOL = descriptor_pool.DescriptorPool()
for _fdp in _FILES.values():
    _POOL.Add(_fdp)
_CLASSES: dict[str, Any] = {
    full: message_factory.GetMessageClass(_POOL.FindMessageTypeByName(full))
    for full in MESSAGE_TYPES
}
_FDS_BYTES = {
    short: descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()
    for short, fdp in _FILES.items()
}


def supported_versions() -> str:
    """``versions 1 and 2``: the readable versions, for error messages."""
    *head, last = (str(v) for v in READABLE_VERSIONS)
    return f"versions {', '.join(head)} and {last}" if head else f"version {last}"


def schema_name(short: str) -> str:
    """``Trajectory`` -> ``lfd_arena.Trajectory``."""
    return f"{PACKAGE}.{short}"


def message_class(name: str) -> Any:
    """The generated message class for a short (``Trajectory``) or full type name."""
    full = name if name.startswith(PACKAGE + ".") else schema_name(name)
    return _CLASSES[full]


def file_descriptor_set(name: str) -> bytes:
    """The serialized ``FileDescriptorSet`` stored as the data of the schema record of one
    message type (short or full name): the one ``.proto`` file defining it."""
    short = name[len(PACKAGE) + 1 :] if name.startswith(PACKAGE + ".") else name
    return _FDS_BYTES[short]
