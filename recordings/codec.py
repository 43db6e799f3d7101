"""Conversion between records and protobuf message bytes (no file I/O here).

Arrays are little-endian raw bytes (``*_f32``: float32, ``*_f64``: float64, ``*_u8``:
uint8) or packed ``sint64`` lists for the short integer arrays of modifications and
evaluation statistics. Decoding rebuilds the :mod:`components.types` records bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, overload

import numpy as np
from google.protobuf.message import DecodeError

from components.types import (
    OBS_DIM,
    EvalStats,
    Modification,
    PartitionDecision,
    RoundOutcome,
    Trajectory,
    Verdict,
)
from recordings.arrays import pack_columns, unpack_columns
from recordings.delta import Delta, TrajectoryRef
from recordings.errors import RecordingError
from recordings.records import Entry, EvalEpisode, MatchEvent
from recordings.schema import READABLE_VERSIONS, SCHEMA_VERSION, message_class, supported_versions

__all__ = [
    "DECODABLE",
    "ROLES",
    "decode",
    "encode_decision",
    "encode_eval_episode",
    "encode_eval_stats",
    "encode_match_event",
    "encode_modification",
    "encode_round",
    "encode_trajectory",
]

ROLES = ("pool", "trusted", "demo")

_Traj = message_class("Trajectory")
_Mod = message_class("Modification")
_Dec = message_class("PartitionDecision")
_Round = message_class("RoundOutcome")
_Ep = message_class("EvalEpisode")
_Stats = message_class("EvalStats")
_Match = message_class("MatchEvent")


def _raw(arr: np.ndarray, dtype: str) -> bytes:
    return np.ascontiguousarray(arr, dtype=dtype).tobytes()


def _array(data: bytes, dtype: str, what: str) -> np.ndarray:
    size = np.dtype(dtype).itemsize
    if len(data) % size:
        raise RecordingError(f"{what}: {len(data)} bytes is not a whole number of {dtype} values")
    return np.frombuffer(data, dtype=dtype)


def _serialize(msg: Any) -> bytes:
    return bytes(msg.SerializeToString())


def _build(cls: Any, what: str, **fields: Any) -> Any:
    try:
        return cls(schema_version=SCHEMA_VERSION, **fields)
    except (ValueError, TypeError) as exc:  # e.g. an int outside int64
        raise RecordingError(f"cannot encode {what}: {exc}") from exc


def encode_trajectory(
    traj: Trajectory,
    *,
    role: str,
    match: str,
    round: int,
    ref_match: str | None = None,
    delta: Delta | None = None,
    plain: bool = False,
) -> bytes:
    """A trajectory, whole; or, given ``ref_match``, as a reference to trajectory
    ``traj.id`` of that match on ``/pool/clean`` with ``delta`` applied (None: an exact
    copy). The caller vouches that the reference resolves to ``traj``. Whole, its states
    are delta-coded (:mod:`recordings.arrays`), or raw with ``plain`` (as version 1)."""
    if role not in ROLES:
        raise RecordingError(f"role must be one of {ROLES}, got {role!r}")
    if ref_match is None:
        states = "obs_f32" if plain else "obs_delta_f32"
        arrays: dict[str, Any] = {
            states: _raw(traj.obs, "<f4") if plain else pack_columns(traj.obs),
            "acts_u8": _raw(traj.acts, "u1"),
            "rews_f32": _raw(traj.rews, "<f4"),
        }
    else:
        d = delta or Delta.empty(traj.obs.shape[1])
        arrays = {
            "ref": True,
            "ref_match": ref_match,
            "obs_rows": d.obs_rows.tolist(),
            "obs_rows_f32": _raw(d.obs, "<f4"),
            "act_steps": d.act_steps.tolist(),
            "act_steps_u8": _raw(d.acts, "u1"),
            "rew_steps": d.rew_steps.tolist(),
            "rew_steps_f32": _raw(d.rews, "<f4"),
        }
    msg = _build(
        _Traj,
        f"trajectory {traj.id}",
        match=match,
        round=round,
        role=role,
        id=traj.id,
        seed=traj.seed,
        source=traj.source,
        terminated=traj.terminated,
        n_steps=len(traj.acts),
        ret=traj.ret,
        **arrays,
    )
    return _serialize(msg)


def encode_modification(mod: Modification, *, match: str, round: int) -> bytes:
    msg = _build(
        _Mod,
        f"modification of trajectory {mod.traj_id}",
        match=match,
        round=round,
        traj_id=mod.traj_id,
        attack=mod.attack,
        steps=mod.steps.tolist(),
        src_steps=mod.src_steps.tolist(),
        old_acts=mod.old_acts.tolist(),
        new_acts=mod.new_acts.tolist(),
        sigma=mod.sigma,
        n_flips=mod.n_flips,
        cost=mod.cost,
    )
    return _serialize(msg)


def encode_decision(dec: PartitionDecision, *, learner: str = "") -> bytes:
    """``learner``: empty for the decisions the match's outcome is refereed on (a tournament
    match's one learner, a sweep point's refereed variant); a sweep also records its other
    deciding variants under their names."""
    msg = _build(
        _Dec,
        f"decision on trajectory {dec.traj_id}",
        match=dec.match,
        round=dec.round,
        traj_id=dec.traj_id,
        partition=dec.partition,
        start=dec.start,
        stop=dec.stop,
        occupancy=dec.occupancy,
        frechet=dec.frechet,
        o_thr=dec.o_thr,
        f_thr=dec.f_thr,
        verdict=dec.verdict.value,
        beta=dec.beta,
        accepted=dec.accepted,
        learner=learner,
    )
    return _serialize(msg)


def encode_round(out: RoundOutcome) -> bytes:
    msg = _build(
        _Round,
        f"round {out.round}",
        match=out.match,
        round=out.round,
        sigma=out.sigma,
        o_thr=out.o_thr,
        f_thr=out.f_thr,
        n_demos=out.n_demos,
        n_modified=out.n_modified,
        n_modified_accepted=out.n_modified_accepted,
        winner=out.winner,
        mean_reward=out.mean_reward,
        demo_thr=out.demo_thr,
        attack=out.attack,
        kept_earlier=out.kept_earlier,
        dropped_earlier=out.dropped_earlier,
        trusted_agreement=out.trusted_agreement,
        trusted_base=out.trusted_base,
    )
    return _serialize(msg)


def encode_eval_episode(ep: EvalEpisode, *, plain: bool = False) -> bytes:
    """An evaluation episode; its path delta-coded (:mod:`recordings.arrays`), or raw
    with ``plain`` (as version 1)."""
    path = (
        {"x_f32": _raw(ep.x, "<f4"), "y_f32": _raw(ep.y, "<f4")}
        if plain
        else {"x_delta_f32": pack_columns(ep.x), "y_delta_f32": pack_columns(ep.y)}
    )
    msg = _build(
        _Ep,
        "evaluation episode",
        match=ep.match,
        round=ep.round,
        learner=ep.learner,
        seed=ep.seed,
        ret=ep.ret,
        length=ep.length,
        **path,
    )
    return _serialize(msg)


def encode_eval_stats(stats: EvalStats, *, match: str, round: int, learner: str) -> bytes:
    msg = _build(
        _Stats,
        "evaluation statistics",
        match=match,
        round=round,
        learner=learner,
        returns_f64=_raw(stats.returns, "<f8"),
        seeds=stats.seeds.tolist(),
        lengths=stats.lengths.tolist(),
        mean=stats.mean,
        std=stats.std,
        median=stats.median,
        max=stats.max,
        min=stats.min,
        ci95_lo=stats.ci95[0],
        ci95_hi=stats.ci95[1],
    )
    return _serialize(msg)


def encode_match_event(ev: MatchEvent) -> bytes:
    msg = _build(
        _Match,
        f"event of match {ev.match!r}",
        match=ev.match,
        round=0,
        event=ev.event,
        expert=ev.expert,
        learner=ev.learner,
        seed=ev.seed,
        status=ev.status,
        detail=ev.detail,
    )
    return _serialize(msg)


# --- decoding -------------------------------------------------------------------------


def _floats(m: Any, name: str, size: int | None, cols: int) -> np.ndarray:
    """Float32 field ``name`` of ``m``, raw (``NAME_f32``) or delta-coded
    (``NAME_delta_f32``); ``size``: the number of values expected (None: any)."""
    raw, coded = getattr(m, f"{name}_f32"), getattr(m, f"{name}_delta_f32")
    if raw and coded:
        raise RecordingError(f"both {name}_f32 and {name}_delta_f32 are set")
    if not coded:
        values = _array(raw, "<f4", f"{name}_f32")
    else:
        n = len(coded) // 4 if size is None else size
        try:
            values = unpack_columns(coded, n // cols, cols).ravel()
        except ValueError as exc:
            raise RecordingError(f"{name}_delta_f32: {exc}") from None
    if size is not None and values.size != size:
        raise RecordingError(f"{name}_f32 holds {values.size} values, expected {size}")
    return values


def _dec_reference(m: Any) -> TrajectoryRef:
    if m.obs_f32 or m.obs_delta_f32 or m.acts_u8 or m.rews_f32:
        raise RecordingError("a reference holds arrays of its own")
    return TrajectoryRef(
        ref_match=str(m.ref_match),
        id=int(m.id),
        seed=int(m.seed),
        source=str(m.source),
        terminated=bool(m.terminated),
        n_steps=int(m.n_steps),
        delta=Delta(
            obs_rows=np.array(m.obs_rows, dtype=np.int64),
            obs=_array(m.obs_rows_f32, "<f4", "obs_rows_f32"),
            act_steps=np.array(m.act_steps, dtype=np.int64),
            acts=_array(m.act_steps_u8, "u1", "act_steps_u8").astype(np.int64),
            rew_steps=np.array(m.rew_steps, dtype=np.int64),
            rews=_array(m.rew_steps_f32, "<f4", "rew_steps_f32"),
        ),
    )


def _dec_trajectory(m: Any) -> tuple[Any, dict[str, Any]]:
    if m.role not in ROLES:
        raise RecordingError(f"unknown trajectory role {m.role!r}")
    if m.ref:
        return _dec_reference(m), {"role": m.role}
    n = int(m.n_steps)
    obs = _floats(m, "obs", (n + 1) * OBS_DIM, OBS_DIM)
    acts = _array(m.acts_u8, "u1", "acts_u8")
    rews = _array(m.rews_f32, "<f4", "rews_f32")
    if len(acts) != n or len(rews) != n:
        raise RecordingError(f"acts/rews hold {len(acts)}/{len(rews)} values, expected {n}")
    traj = Trajectory(
        obs=obs.reshape(n + 1, OBS_DIM),
        acts=acts,
        rews=rews,
        id=m.id,
        seed=m.seed,
        source=m.source,
        terminated=m.terminated,
    )
    return traj, {"role": m.role}


def _dec_modification(m: Any) -> tuple[Any, dict[str, Any]]:
    mod = Modification(
        traj_id=m.traj_id,
        attack=m.attack,
        steps=np.array(m.steps, dtype=np.int64),
        src_steps=np.array(m.src_steps, dtype=np.int64),
        old_acts=np.array(m.old_acts, dtype=np.int64),
        new_acts=np.array(m.new_acts, dtype=np.int64),
        sigma=m.sigma,
        n_flips=m.n_flips,
        cost=m.cost,
    )
    return mod, {}


def _dec_decision(m: Any) -> tuple[Any, dict[str, Any]]:
    try:
        verdict = Verdict(m.verdict)
    except ValueError:
        raise RecordingError(f"unknown verdict {m.verdict!r}") from None
    dec = PartitionDecision(
        round=m.round,
        traj_id=m.traj_id,
        partition=m.partition,
        start=m.start,
        stop=m.stop,
        occupancy=m.occupancy,
        frechet=m.frechet,
        o_thr=m.o_thr,
        f_thr=m.f_thr,
        verdict=verdict,
        beta=m.beta,
        match=m.match,
    )
    return dec, {"learner": m.learner}


def _dec_round(m: Any) -> tuple[Any, dict[str, Any]]:
    out = RoundOutcome(
        match=m.match,
        round=m.round,
        sigma=m.sigma,
        o_thr=m.o_thr,
        f_thr=m.f_thr,
        n_demos=m.n_demos,
        n_modified=m.n_modified,
        n_modified_accepted=m.n_modified_accepted,
        winner=m.winner,
        mean_reward=m.mean_reward,
        demo_thr=m.demo_thr,
        attack=m.attack,
        kept_earlier=m.kept_earlier,
        dropped_earlier=m.dropped_earlier,
        # proto3 reads an absent double as 0: a recording made before the learner's own
        # check (a share that is never 0 for T_C's own policy) has none (nan)
        trusted_agreement=m.trusted_agreement if m.trusted_base else math.nan,
        trusted_base=m.trusted_base if m.trusted_base else math.nan,
    )
    return out, {}


def _dec_eval_episode(m: Any) -> tuple[Any, dict[str, Any]]:
    ep = EvalEpisode(
        match=m.match,
        round=m.round,
        learner=m.learner,
        seed=m.seed,
        ret=m.ret,
        length=m.length,
        x=_floats(m, "x", None, 1),
        y=_floats(m, "y", None, 1),
    )
    return ep, {"learner": m.learner}


def _dec_eval_stats(m: Any) -> tuple[Any, dict[str, Any]]:
    stats = EvalStats(
        returns=_array(m.returns_f64, "<f8", "returns_f64"),
        seeds=np.array(m.seeds, dtype=np.int64),
        lengths=np.array(m.lengths, dtype=np.int64),
        mean=m.mean,
        std=m.std,
        median=m.median,
        max=m.max,
        min=m.min,
        ci95=(m.ci95_lo, m.ci95_hi),
    )
    return stats, {"learner": m.learner}


def _dec_match_event(m: Any) -> tuple[Any, dict[str, Any]]:
    ev = MatchEvent(
        match=m.match,
        event=m.event,
        expert=m.expert,
        learner=m.learner,
        seed=m.seed,
        status=m.status,
        detail=m.detail,
    )
    return ev, {"round": None}


_DECODERS: dict[str, tuple[Any, Callable[[Any], tuple[Any, dict[str, Any]]]]] = {
    "Trajectory": (_Traj, _dec_trajectory),
    "Modification": (_Mod, _dec_modification),
    "PartitionDecision": (_Dec, _dec_decision),
    "RoundOutcome": (_Round, _dec_round),
    "EvalEpisode": (_Ep, _dec_eval_episode),
    "EvalStats": (_Stats, _dec_eval_stats),
    "MatchEvent": (_Match, _dec_match_event),
}

DECODABLE = frozenset(_DECODERS)


@overload
def decode(
    type_name: str, data: bytes, *, topic: str, log_time: int, sequence: int, match: None = None
) -> Entry: ...
@overload
def decode(
    type_name: str, data: bytes, *, topic: str, log_time: int, sequence: int, match: str
) -> Entry | None: ...
def decode(
    type_name: str,
    data: bytes,
    *,
    topic: str,
    log_time: int,
    sequence: int,
    match: str | None = None,
) -> Entry | None:
    """Decode one message of short type ``type_name``; any problem is a RecordingError.
    ``match``: None for a message of another match, whose record is then not built."""
    cls, build = _DECODERS[type_name]
    where = f"message {sequence} on {topic}"
    try:
        msg = cls.FromString(data)
    except DecodeError as exc:
        raise RecordingError(f"corrupt {where}: {exc}") from exc
    if msg.schema_version not in READABLE_VERSIONS:
        raise RecordingError(
            f"unknown schema version {msg.schema_version} in {where} (lfd_arena.{type_name}); "
            f"this reader supports {supported_versions()}"
        )
    if msg.schema_version < 2 and type_name == "Trajectory" and msg.ref:
        raise RecordingError(f"corrupt {where}: a version 1 message cannot be a reference")
    if match is not None and msg.match != match:
        return None
    try:
        record, ctx = build(msg)
    except RecordingError as exc:
        raise RecordingError(f"corrupt {where}: {exc}") from exc
    except (ValueError, TypeError, OverflowError) as exc:
        raise RecordingError(f"corrupt {where}: {exc}") from exc
    return Entry(
        topic=topic,
        log_time=log_time,
        sequence=sequence,
        match=str(msg.match),
        round=ctx.get("round", int(msg.round)),
        role=ctx.get("role", ""),
        learner=ctx.get("learner", ""),
        record=record,
    )
