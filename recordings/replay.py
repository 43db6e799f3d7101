"""Replay a recording in the Rerun viewer: :func:`replay_to_rrd` turns ``RUN.mcap`` into ``RUN.rrd``.

The replay reads nothing but the MCAP file (plus the environment's fixed geometry from
:mod:`components.env`), so a run can be inspected offline long after it ran. What the
viewer shows, the entity paths, the colors and the markers are described in the section
"Replay in Rerun" of ``recordings/README.md``.

Everything is logged in bulk: the demonstrations, partitions, verdict markers, modified
steps and evaluation episodes of a round are a few batched entities, one call each, and
each time series and decision log of a match is one ``send_columns`` call. The chunk count
then grows with the rounds, not with the partitions (a per-partition ``log`` cost a chunk
each: 43,423 for the default tournament, more than ``rerun rrd verify`` can index).

Rerun is imported lazily: the rest of the package works without it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import uuid
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from components.types import Modification, PartitionDecision, RoundOutcome, Trajectory, Verdict
from recordings._io import atomic_path
from recordings.errors import RecordingError
from recordings.records import EvalEpisode

__all__ = [
    "ADVERSARIAL_COLOR",
    "APPLICATION_ID",
    "CLEAN_COLOR",
    "MODIFIED_STEP_COLOR",
    "VERDICT_COLORS",
    "VERDICT_RADII",
    "entity_part",
    "recording_id_for",
    "replay_to_rrd",
]

APPLICATION_ID = "lfd-arena"
"""Rerun application id of every replay."""

CLEAN_COLOR = (40, 200, 80)
"""Partition without any modified step (ground truth): green."""
ADVERSARIAL_COLOR = (230, 40, 40)
"""Partition holding at least one modified step (ground truth): red."""
MODIFIED_STEP_COLOR = (255, 120, 120)
"""Dots on the states whose step the expert overwrote: light red."""
UNDECIDED_RADIUS = -1.25
"""Line radius (UI points) of a demonstration path without decisions."""

VERDICT_RADII = {
    Verdict.ACCEPT_HI: -3.0,
    Verdict.ACCEPT_MID: -1.75,
    Verdict.REJECT: -0.75,
}
"""Line radius of a partition path by verdict. Negative: UI points, independent of zoom."""
VERDICT_COLORS = {
    Verdict.ACCEPT_HI: (70, 140, 255),
    Verdict.ACCEPT_MID: (255, 190, 0),
    Verdict.REJECT: (150, 150, 150),
}
"""Color of the verdict marker at the middle of a partition."""
VERDICT_MARKER_RADIUS = -3.5

PAD_COLOR = (250, 210, 60)
GROUND_COLOR = (85, 85, 90)
EVAL_COLORS = ((0, 200, 255), (200, 90, 255), (255, 255, 255), (255, 150, 40))
"""Colors of the evaluation episodes, one per learner (no green and no red)."""
LOG_LEVELS = {Verdict.ACCEPT_HI: "INFO", Verdict.ACCEPT_MID: "INFO", Verdict.REJECT: "WARN"}

PROGRESS_MIN_RECORDS = 200
"""A progress bar is shown from this many demonstrations plus evaluation episodes on."""

_SAFE = re.compile(r"[^A-Za-z0-9_.\-]+")


# -- small helpers ----------------------------------------------------------------------------


def _import_rerun() -> Any:
    try:
        import rerun as rr
        import rerun.blueprint  # a submodule: make sure it imports too
    except ImportError as exc:
        raise RecordingError(
            f"replay needs the rerun-sdk package (pip install rerun-sdk): {exc}"
        ) from None
    return rr


def entity_part(text: str) -> str:
    """A readable entity-path part for an id: anything but ``A-Za-z0-9_.-`` becomes ``_``.

    ``sweep/seed=0/attack=reward-gradient/sigma=0.3`` -> ``sweep_seed_0_attack_reward-gradient_sigma_0.3``;
    the empty match id (outside a tournament) becomes ``_``."""
    part = _SAFE.sub("_", str(text)).strip(".")
    return part or "_"


def _match_parts(matches: Iterable[str]) -> dict[str, str]:
    """Entity part per match id; ids that sanitise to the same part get a short hash suffix."""
    ids = sorted(set(matches))
    parts = {m: entity_part(m) for m in ids}
    seen: defaultdict[str, list[str]] = defaultdict(list)
    for m, p in parts.items():
        seen[p].append(m)
    for p, group in seen.items():
        if len(group) > 1:
            for m in group:
                parts[m] = f"{p}~{hashlib.sha1(m.encode()).hexdigest()[:6]}"
    return parts


def recording_id_for(rec: Any) -> str:
    """A recording id derived from the run, not from chance: a UUID (version 5) of the file's
    ``lfd_arena.format`` and ``lfd_arena.run`` metadata and its message counts. Replaying the
    same run twice gives the same id; a copied or moved file keeps it."""
    from recordings.writer import FORMAT_METADATA, RUN_METADATA

    meta = rec.metadata()
    key = json.dumps(
        {
            "format": meta.get(FORMAT_METADATA, {}),
            "run": meta.get(RUN_METADATA, {}),
            "messages": rec.message_counts(),
            "library": rec.library,
        },
        sort_keys=True,
    )
    if not meta.get(FORMAT_METADATA) and not meta.get(RUN_METADATA):
        key += str(Path(rec.path).resolve())  # no run identity in the file: use where it is
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "lfd-arena:" + key))


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _fmt(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.3g}"


def _finite(x: float) -> bool:
    return math.isfinite(x)


@dataclasses.dataclass
class _Round:
    """Everything of one (match, round) that the replay draws."""

    match: str
    round: int
    demos: list[Trajectory] = dataclasses.field(default_factory=list)
    mods: dict[int, Modification] = dataclasses.field(default_factory=dict)
    decisions: defaultdict[int, list[PartitionDecision]] = dataclasses.field(
        default_factory=lambda: defaultdict(list)
    )
    outcome: RoundOutcome | None = None
    episodes: list[EvalEpisode] = dataclasses.field(default_factory=list)

    @property
    def n_records(self) -> int:
        return len(self.demos) + len(self.episodes)


def _collect(
    rec: Any, *, match: str | None, round: int | None, trajectory: int | None
) -> dict[tuple[str, int], _Round]:
    rounds: dict[tuple[str, int], _Round] = {}

    def slot(m: str, r: int) -> _Round:
        key = (m, int(r))
        if key not in rounds:
            rounds[key] = _Round(m, int(r))
        return rounds[key]

    for e in rec.entries("/demos", match=match, round=round):
        if trajectory is None or e.record.id == trajectory:
            slot(e.match, e.round).demos.append(e.record)
    for e in rec.entries("/modifications", match=match, round=round):
        if trajectory is None or e.record.traj_id == trajectory:
            slot(e.match, e.round).mods[e.record.traj_id] = e.record
    for d in rec.decisions(match=match, round=round):
        if trajectory is None or d.traj_id == trajectory:
            slot(d.match, d.round).decisions[d.traj_id].append(d)
    selected = set(rounds) if trajectory is not None else None
    for out in rec.rounds(match=match):
        if round is not None and out.round != round:
            continue
        if selected is None or (out.match, out.round) in selected:
            slot(out.match, out.round).outcome = out
    for ep in rec.eval_episodes(match=match, round=round):
        if selected is None or (ep.match, ep.round) in selected:
            slot(ep.match, ep.round).episodes.append(ep)
    for r in rounds.values():
        for decs in r.decisions.values():
            decs.sort(key=lambda d: d.partition)
    return dict(sorted(rounds.items()))


def _modified_steps(mod: Modification | None, start: int, stop: int) -> np.ndarray:
    if mod is None:
        return np.zeros(0, np.int64)
    steps = np.sort(mod.steps)
    return steps[(steps >= start) & (steps < stop)]


def decision_line(dec: PartitionDecision, modified: bool) -> str:
    """One line of the decision log, readable on its own."""
    where = (
        f"match {dec.match or '-'} round {dec.round} demo {dec.traj_id} partition {dec.partition}"
    )
    return (
        f"{where}: o={_fmt(dec.occupancy)} (thr {_fmt(dec.o_thr)}) "
        f"f={_fmt(dec.frechet)} (thr {_fmt(dec.f_thr)}) -> {dec.verdict.value} "
        f"[{'modified' if modified else 'clean'}] steps {dec.start}-{dec.stop - 1}, "
        f"beta={_fmt(dec.beta)}"
    )


def outcome_line(out: RoundOutcome) -> str:
    return (
        f"match {out.match or '-'} round {out.round}: {out.winner} wins; sigma_adv="
        f"{_fmt(out.sigma)}, o_Thr={_fmt(out.o_thr)}, f_Thr={_fmt(out.f_thr)}, "
        f"{out.n_modified}/{out.n_demos} demos modified, {out.n_modified_accepted} of them "
        f"accepted, mean reward {_fmt(out.mean_reward)}"
    )


# -- the replay ------------------------------------------------------------------------------


class _Replayer:
    def __init__(self, rr: Any, stream: Any, match_parts: dict[str, str]) -> None:
        self.rr = rr
        self.rec = stream
        self.parts = match_parts
        self.learner_colors: dict[str, tuple[int, int, int]] = {}
        from components.env import obs_to_world

        self.obs_to_world = obs_to_world

    def world(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        wx, wy = self.obs_to_world(np.asarray(x, np.float64), np.asarray(y, np.float64))
        return np.column_stack([wx, wy]).astype(np.float32)

    def at(self, round: int, step: int | None = 0) -> None:
        self.rec.set_time("round", sequence=int(round))
        if step is None:
            self.rec.disable_timeline("step")
        else:
            self.rec.set_time("step", sequence=int(step))

    # static scene ---------------------------------------------------------------------

    def landing_area(self, seeds: Sequence[int]) -> None:
        rr = self.rr
        from gymnasium.envs.box2d import lunar_lander as ll

        w = ll.VIEWPORT_W / ll.SCALE
        h = ll.VIEWPORT_H / ll.SCALE
        pad_y = h / 4
        pad_x1 = pad_x2 = None
        strips: list[np.ndarray] = []
        labels: list[str] = []
        for seed in sorted(set(seeds)):
            try:
                from components.env import terrain

                t = terrain(int(seed))
            except Exception:  # no Box2D: fall back to the flat ground below
                strips, labels = [], []
                break
            pad_x1, pad_x2, pad_y = float(t["pad_x1"]), float(t["pad_x2"]), float(t["pad_y"])
            gx = np.asarray(t["ground_x"], np.float32)
            gy = np.asarray(t["ground_y"], np.float32)
            strips.append(np.column_stack([gx, gy]))
            labels.append(f"ground of seed {int(seed)}")
        if pad_x1 is None:  # the pad is the same for every seed: the middle of the chunks
            chunk_x = [w / 10 * i for i in range(11)]
            pad_x1, pad_x2 = chunk_x[10 // 2 - 1], chunk_x[10 // 2 + 1]
        if not strips:
            strips = [np.array([[0.0, pad_y], [w, pad_y]], np.float32)]
            labels = ["flat ground at the pad's height"]
        self.rec.log(
            "landing_area/ground",
            rr.LineStrips2D(
                strips,
                colors=[GROUND_COLOR],
                radii=[-0.75],
                labels=labels,
                show_labels=False,
            ),
            static=True,
        )
        self.rec.log(
            "landing_area/pad",
            rr.LineStrips2D(
                [[[pad_x1, pad_y], [pad_x2, pad_y]]],
                colors=[PAD_COLOR],
                radii=[-4.0],
                labels=["landing pad"],
                show_labels=False,
            ),
            rr.Points2D([[pad_x1, pad_y], [pad_x2, pad_y]], colors=[PAD_COLOR], radii=[-5.0]),
            static=True,
        )
        # the world is y-up; Rerun's 2-D views are y-down: flip the display, not the data
        for root in ("landing_area", "match"):
            self.rec.log(root, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)

    # one round: a handful of batched entities -------------------------------------------

    def round_geometry(self, rnd: _Round, base: str) -> None:
        """The demonstrations of one round as four batched entities (``demos``, ``partitions``,
        ``verdicts``, ``modified_steps``, plus ``paths`` for demonstrations without decisions),
        each logged in one call: one row and one chunk per entity, whatever the demo count."""
        rr = self.rr
        if not rnd.demos:
            return
        self.at(rnd.round)
        mods = [rnd.mods.get(d.id) for d in rnd.demos]
        self.rec.log(
            f"{base}/demos",
            rr.AnyValues(
                traj_id=np.array([d.id for d in rnd.demos], np.int64),
                seed=np.array([d.seed for d in rnd.demos], np.int64),
                source=[d.source for d in rnd.demos],
                n_steps=np.array([len(d) for d in rnd.demos], np.int64),
                ret=np.array([d.ret for d in rnd.demos], np.float64),
                modified=np.array([m is not None for m in mods], np.bool_),
                attack=[m.attack if m is not None else "" for m in mods],
                n_modified_steps=np.array(
                    [m.n_steps if m is not None else 0 for m in mods], np.int64
                ),
            ),
        )
        part = _Strips()  # partitions of decided demonstrations
        whole = _Strips()  # demonstrations nobody decided on
        part_values: defaultdict[str, list[Any]] = defaultdict(list)
        markers: list[np.ndarray] = []
        marker_colors: list[tuple[int, int, int]] = []
        marker_labels: list[str] = []
        dots: list[np.ndarray] = []
        dot_labels: list[str] = []
        for demo, mod in zip(rnd.demos, mods, strict=True):
            decs = rnd.decisions.get(demo.id, [])
            xy = self.world(demo.obs[:, 0], demo.obs[:, 1])
            if not decs:  # one path, colored by the ground truth
                steps = _modified_steps(mod, 0, len(demo))
                whole.add(
                    xy,
                    ADVERSARIAL_COLOR if mod is not None else CLEAN_COLOR,
                    UNDECIDED_RADIUS,
                    f"demo {demo.id}: no decision"
                    + (f", {mod.n_steps} modified steps" if mod is not None else ", clean"),
                )
                if len(steps):
                    dots.append(xy[steps])
                    dot_labels += [f"demo {demo.id} step {int(s)}" for s in steps]
                continue
            for dec in decs:
                start = min(max(dec.start, 0), len(demo))
                stop = min(max(dec.stop, start + 1), len(demo))
                steps = _modified_steps(mod, dec.start, dec.stop)
                modified = len(steps) > 0
                seg = xy[start : stop + 1]  # the states of steps start..stop-1 and the next one
                part.add(
                    seg,
                    ADVERSARIAL_COLOR if modified else CLEAN_COLOR,
                    VERDICT_RADII[dec.verdict],
                    f"demo {demo.id} partition {dec.partition}: {dec.verdict.value}",
                )
                for key, value in (
                    ("traj_id", demo.id),
                    ("partition", dec.partition),
                    ("start", dec.start),
                    ("stop", dec.stop),
                    ("occupancy", dec.occupancy),
                    ("frechet", dec.frechet),
                    ("o_thr", dec.o_thr),
                    ("f_thr", dec.f_thr),
                    ("verdict", dec.verdict.value),
                    ("beta", dec.beta),
                    ("modified", modified),
                    ("n_modified_steps", len(steps)),
                ):
                    part_values[key].append(value)
                markers.append(seg[len(seg) // 2])
                marker_colors.append(VERDICT_COLORS[dec.verdict])
                marker_labels.append(dec.verdict.value)
                if modified:
                    dots.append(xy[steps])
                    dot_labels += [f"demo {demo.id} step {int(s)}" for s in steps]
        if whole:
            self.rec.log(f"{base}/paths", whole.archetype(rr))
        if part:
            self.rec.log(
                f"{base}/partitions",
                part.archetype(rr),
                rr.AnyValues(**{k: _column(v) for k, v in part_values.items()}),
            )
            self.rec.log(
                f"{base}/verdicts",
                rr.Points2D(
                    np.array(markers, np.float32),
                    colors=np.array(marker_colors, np.uint8),
                    radii=[VERDICT_MARKER_RADIUS],
                    labels=marker_labels,
                    show_labels=False,
                ),
            )
        if dots:
            self.rec.log(
                f"{base}/modified_steps",
                rr.Points2D(
                    np.concatenate(dots),
                    colors=[MODIFIED_STEP_COLOR],
                    radii=[-1.5],
                    labels=dot_labels,
                    show_labels=False,
                ),
            )

    def episodes(self, rnd: _Round, base: str) -> None:
        """The evaluation episodes of one round, per learner: every path in one batch
        (``paths``) and the landers of all episodes animated on ``step`` in one
        ``send_columns`` call (``lander``, instance k = episode k; an episode that ended stays
        at its last position)."""
        rr = self.rr
        by_learner: dict[str, list[tuple[int, EvalEpisode]]] = {}
        for ep in rnd.episodes:
            eps = by_learner.setdefault(ep.learner, [])
            eps.append((len(eps), ep))
        for learner, eps in by_learner.items():
            if learner not in self.learner_colors:
                self.learner_colors[learner] = EVAL_COLORS[
                    len(self.learner_colors) % len(EVAL_COLORS)
                ]
            color = self.learner_colors[learner]
            drawn = [(k, ep) for k, ep in eps if len(ep.x) > 0]
            if not drawn:
                continue
            xys = [self.world(ep.x, ep.y) for _, ep in drawn]
            path = f"{base}/eval/{entity_part(learner)}"
            self.at(rnd.round)
            self.rec.log(
                f"{path}/paths",
                rr.LineStrips2D(
                    xys,
                    colors=[color],
                    radii=[-0.6],
                    labels=[
                        f"{ep.learner} seed {ep.seed}: return {_fmt(ep.ret)}" for _, ep in drawn
                    ],
                    show_labels=False,
                ),
                rr.AnyValues(
                    episode=np.array([k for k, _ in drawn], np.int64),
                    learner=[ep.learner for _, ep in drawn],
                    seed=np.array([ep.seed for _, ep in drawn], np.int64),
                    ret=np.array([ep.ret for _, ep in drawn], np.float64),
                    length=np.array([ep.length for _, ep in drawn], np.int64),
                ),
            )
            n = max(len(xy) for xy in xys)
            pos = np.empty((n, len(xys), 2), np.float32)
            for i, xy in enumerate(xys):
                pos[: len(xy), i] = xy
                pos[len(xy) :, i] = xy[-1]
            self.rec.send_columns(
                f"{path}/lander",
                indexes=[
                    rr.TimeColumn("round", sequence=np.full(n, rnd.round, np.int64)),
                    rr.TimeColumn("step", sequence=np.arange(n, dtype=np.int64)),
                ],
                columns=[
                    *rr.Points2D.columns(positions=pos.reshape(-1, 2)).partition(
                        np.full(n, len(xys), np.int64)
                    ),
                    *rr.Points2D.columns(
                        colors=np.tile(np.array(color, np.uint8), (n, 1)),
                        radii=np.full(n, -3.0, np.float32),
                    ),
                ],
            )

    # one match: every round's scalars and log lines in one call per entity ---------------

    def match_scalars(self, rounds: Sequence[_Round], mpart: str) -> None:
        """Each series of the match sent once with ``send_columns`` on ``round``; non-finite
        values are left out (not plotted)."""
        rr = self.rr
        series: dict[str, tuple[str, list[int], list[float]]] = {}

        def point(path: str, name: str, r: int, value: float) -> None:
            _, rs, vs = series.setdefault(path, (name, [], []))
            if _finite(value):
                rs.append(r)
                vs.append(float(value))

        for rnd in rounds:
            r = rnd.round
            out = rnd.outcome
            if out is not None:
                point(f"stats/game/{mpart}/sigma_adv", "sigma_adv", r, out.sigma)
                point(
                    f"stats/game/{mpart}/expert_won",
                    "expert won (1) / learner won (0)",
                    r,
                    1.0 if out.winner == "expert" else 0.0,
                )
                point(f"stats/reward/{mpart}/mean_reward", "mean reward", r, out.mean_reward)
            decs = [d for ds in rnd.decisions.values() for d in ds]
            o_thr = out.o_thr if out is not None else (decs[0].o_thr if decs else math.nan)
            f_thr = out.f_thr if out is not None else (decs[0].f_thr if decs else math.nan)
            if out is not None or decs:
                point(f"stats/occupancy/{mpart}/o_thr", "o_Thr", r, o_thr)
                point(f"stats/frechet/{mpart}/f_thr", "f_Thr", r, f_thr)
            by_part: defaultdict[int, list[PartitionDecision]] = defaultdict(list)
            for d in decs:
                by_part[d.partition].append(d)
            for i, ds in sorted(by_part.items()):
                o = [d.occupancy for d in ds if _finite(d.occupancy)]
                f = [d.frechet for d in ds if _finite(d.frechet)]
                if o:
                    point(
                        f"stats/occupancy/{mpart}/partition_{i}",
                        f"mean o, partition {i}",
                        r,
                        float(np.mean(o)),
                    )
                if f:
                    point(
                        f"stats/frechet/{mpart}/partition_{i}",
                        f"mean f, partition {i}",
                        r,
                        float(np.mean(f)),
                    )
        for path, (name, rs, vs) in series.items():
            self.rec.log(
                path,
                rr.SeriesLines(names=[name], widths=[1.5]),
                rr.SeriesPoints(names=[name], marker_sizes=[3.0]),
                static=True,
            )
            if rs:
                self.rec.send_columns(
                    path,
                    indexes=[rr.TimeColumn("round", sequence=np.array(rs, np.int64))],
                    columns=rr.Scalars.columns(scalars=np.array(vs, np.float64)),
                )

    def match_log(self, rounds: Sequence[_Round], mpart: str) -> None:
        """Every decision and outcome line of the match in one ``send_columns`` call."""
        rr = self.rr
        texts: list[str] = []
        levels: list[str] = []
        at: list[int] = []
        for rnd in rounds:
            demo_ids = [d.id for d in rnd.demos]
            order = demo_ids + sorted(set(rnd.decisions) - set(demo_ids))
            for traj_id in order:
                mod = rnd.mods.get(traj_id)
                for dec in rnd.decisions.get(traj_id, []):
                    modified = len(_modified_steps(mod, dec.start, dec.stop)) > 0
                    texts.append(decision_line(dec, modified))
                    levels.append(LOG_LEVELS[dec.verdict])
                    at.append(rnd.round)
            if rnd.outcome is not None:
                texts.append(outcome_line(rnd.outcome))
                levels.append("INFO")
                at.append(rnd.round)
        if not texts:
            return
        self.rec.send_columns(
            f"log/{mpart}",
            indexes=[
                rr.TimeColumn("round", sequence=np.array(at, np.int64)),
                rr.TimeColumn("step", sequence=np.zeros(len(at), np.int64)),
            ],
            columns=rr.TextLog.columns(text=texts, level=levels),
        )


class _Strips:
    """Line strips of one batched entity, with a color, a radius and a label each."""

    def __init__(self) -> None:
        self.strips: list[np.ndarray] = []
        self.colors: list[tuple[int, int, int]] = []
        self.radii: list[float] = []
        self.labels: list[str] = []

    def __bool__(self) -> bool:
        return bool(self.strips)

    def add(self, xy: np.ndarray, color: tuple[int, int, int], radius: float, label: str) -> None:
        self.strips.append(xy)
        self.colors.append(color)
        self.radii.append(radius)
        self.labels.append(label)

    def archetype(self, rr: Any) -> Any:
        return rr.LineStrips2D(
            self.strips,
            colors=np.array(self.colors, np.uint8),
            radii=np.array(self.radii, np.float32),
            labels=self.labels,
            show_labels=False,
        )


def _column(values: list[Any]) -> Any:
    """A per-instance ``AnyValues`` column: numbers as numpy arrays, anything else as a list."""
    if all(isinstance(v, bool | np.bool_) for v in values):
        return np.array(values, np.bool_)
    if all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in values):
        return np.array(values, np.int64)
    if all(isinstance(v, float | int | np.floating | np.integer) for v in values):
        return np.array(values, np.float64)
    return list(values)


def _blueprint(rr: Any) -> Any:
    rrb = rr.blueprint
    from rerun.blueprint.encodings import TextLogColumn

    bounds = rrb.VisualBounds2D(x_range=[0.0, 20.0], y_range=[-13.8, -0.5])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(
                name="landing area (world coordinates)",
                origin="/",
                contents=["+ /landing_area/**", "+ /match/**"],
                visual_bounds=bounds,
                background=[20, 20, 28],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="sigma_adv, expert won", origin="/stats/game"),
                rrb.TimeSeriesView(name="o per partition vs o_Thr", origin="/stats/occupancy"),
                rrb.TimeSeriesView(name="f per partition vs f_Thr", origin="/stats/frechet"),
                rrb.TimeSeriesView(name="mean reward", origin="/stats/reward"),
            ),
            rrb.TextLogView(
                name="decisions",
                origin="/log",
                columns=rrb.TextLogColumns(
                    timeline_columns=["round"],
                    text_log_columns=[
                        TextLogColumn("EntityPath", visible=False),
                        "LogLevel",
                        "Body",
                    ],
                ),
            ),
            column_shares=[3, 2, 2],
        ),
        rrb.TimePanel(timeline="round", state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=False,
    )


def viewer_command(path: Path) -> list[str]:
    """The native viewer on ``path``; its server listens on 127.0.0.1 only (Rerun's default
    bind address is 0.0.0.0)."""
    exe = shutil.which("rerun")
    cmd = [exe] if exe else [sys.executable, "-m", "rerun_cli"]
    return [*cmd, "--bind", "127.0.0.1", str(path)]


def _spawn_viewer(path: Path) -> None:
    subprocess.Popen(  # detached: the replay never waits for the viewer
        viewer_command(path),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def replay_to_rrd(
    mcap_path: str | os.PathLike[str],
    rrd_path: str | os.PathLike[str] | None = None,
    *,
    match: str | None = None,
    round: int | None = None,
    trajectory: int | None = None,
    progress: bool = True,
    spawn: bool = False,
) -> Path:
    """Write the Rerun recording of ``mcap_path`` (default: ``RUN.rrd`` next to ``RUN.mcap``).

    ``match``, ``round`` and ``trajectory`` (a demonstration id) select what is replayed;
    ``None`` means all. The output is written to a temporary file in the same directory and
    renamed at the end, so it is never half-written; an existing ``rrd_path`` is replaced
    (the ``lfd-arena replay`` command refuses that without ``--overwrite``). ``progress``
    shows a tqdm bar on large recordings. ``spawn=True`` then opens the file in the native
    viewer, detached; without a display (``DISPLAY``/``WAYLAND_DISPLAY``) it raises
    ``RecordingError`` before doing anything. Returns the path written.

    Raises :class:`RecordingError` (a ``ValueError``, one line) for a bad recording, a
    selection with nothing in it, or a missing rerun-sdk.
    """
    src = Path(mcap_path)
    dst = Path(rrd_path) if rrd_path is not None else src.with_suffix(".rrd")
    if spawn and not _has_display():
        raise RecordingError(
            "cannot spawn the Rerun viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"open {dst} elsewhere or serve it with `rerun --serve-web {dst}`"
        )
    if dst.suffix != ".rrd":
        raise RecordingError(f"{dst}: the output must end in .rrd")
    if src.exists() and dst.exists() and src.resolve() == dst.resolve():
        raise RecordingError(f"{dst}: the output would replace the recording itself")
    if dst.is_dir():
        raise RecordingError(f"{dst}: is a directory")
    rr = _import_rerun()
    from recordings.reader import open_recording

    with open_recording(src) as rec:
        rounds = _collect(rec, match=match, round=round, trajectory=trajectory)
        if not rounds:
            what = ", ".join(
                f"{k} {v}"
                for k, v in (("match", match), ("round", round), ("trajectory", trajectory))
                if v is not None
            )
            raise RecordingError(
                f"{src}: nothing to replay"
                + (f" for {what}" if what else ": no demonstrations, decisions, rounds or episodes")
            )
        rec_id = recording_id_for(rec)
    if not dst.parent.is_dir():
        raise RecordingError(f"{dst}: directory {dst.parent} does not exist")
    with atomic_path(dst, overwrite=True, suffix=".partial") as tmp:
        _write(rr, tmp, rounds, rec_id, src, progress)
    if spawn:
        _spawn_viewer(dst)
    return dst


def _write(
    rr: Any,
    tmp: Path,
    rounds: dict[tuple[str, int], _Round],
    rec_id: str,
    src: Path,
    progress: bool,
) -> None:
    from tqdm import tqdm

    stream = rr.RecordingStream(APPLICATION_ID, recording_id=rec_id, send_properties=True)
    stream.set_log_time_enabled(False)  # only our timelines: `round` and `step`
    stream.set_log_tick_enabled(False)
    stream.save(tmp)
    parts = _match_parts(m for m, _ in rounds)
    total = sum(r.n_records for r in rounds.values())
    with stream:
        stream.send_recording_name(src.name)
        stream.send_blueprint(_blueprint(rr), make_active=True, make_default=True)
        rep = _Replayer(rr, stream, parts)
        rep.landing_area([d.seed for r in rounds.values() for d in r.demos])
        for m, mpart in parts.items():
            stream.log(f"match/{mpart}", rr.AnyValues(match=m), static=True)
        with tqdm(
            total=total,
            desc=f"replay {src.name}",
            unit="rec",
            disable=not progress or total < PROGRESS_MIN_RECORDS,
            file=sys.stderr,
            leave=False,
        ) as bar:
            # the small things first, so a viewer streaming the file fills the plots and
            # the log before the many paths arrive
            by_match: defaultdict[str, list[_Round]] = defaultdict(list)
            for (m, _r), rnd in rounds.items():
                by_match[m].append(rnd)
            for m, rnds in by_match.items():
                rep.match_scalars(rnds, parts[m])
                rep.match_log(rnds, parts[m])
            for (m, r), rnd in rounds.items():
                base = f"match/{parts[m]}/round/{r}"
                rep.round_geometry(rnd, base)
                rep.episodes(rnd, base)
                bar.update(rnd.n_records)
        stream.flush()
    del stream
