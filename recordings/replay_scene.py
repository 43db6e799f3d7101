"""The Rerun side of a replay's paths: colors, markers, batched entities per (match, round).

The per-match series, logs and the blueprint are in :mod:`recordings.replay_overview`."""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np

from components.types import Modification, PartitionDecision, Trajectory, Verdict
from recordings.records import EvalEpisode
from recordings.replay_rounds import (
    ReplayRound,
    entity_part,
    fmt,
    modified_steps,
)

__all__ = [
    "ADVERSARIAL_COLOR",
    "CLEAN_COLOR",
    "MODIFIED_STEP_COLOR",
    "UNDECIDED_RADIUS",
    "VERDICT_COLORS",
    "VERDICT_RADII",
    "Replayer",
]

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
EVAL_DRAW_ORDER = 5.0
"""Evaluation paths are drawn below the demonstrations (whose line strips have Rerun's
default draw order, 20)."""


class Replayer:
    def __init__(self, rr: Any, stream: Any, match_parts: dict[str, str]) -> None:
        self.rr = rr
        self.rec = stream
        self.parts = match_parts
        self.learner_colors: dict[str, tuple[int, int, int]] = {}
        self.logged: defaultdict[str, list[str]] = defaultdict(list)
        """Entities logged per round (by its base path), for :meth:`clear_earlier`."""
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

    def round_geometry(self, rnd: ReplayRound, base: str) -> None:
        """The demonstrations of one round as four batched entities (``demos``, ``partitions``,
        ``verdicts``, ``modified_steps``, plus ``paths`` for demonstrations without decisions),
        each logged in one call: one row and one chunk per entity, whatever the demo count."""
        rr = self.rr
        if not rnd.demos:
            return
        self.at(rnd.round)
        mods = [rnd.mods.get(d.id) for d in rnd.demos]
        self._log(
            base,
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
        drawing = _RoundDrawing()
        for demo, mod in zip(rnd.demos, mods, strict=True):
            xy = self.world(demo.obs[:, 0], demo.obs[:, 1])
            drawing.add_demo(demo, mod, rnd.decisions.get(demo.id, []), xy)
        self._log_drawing(drawing, base)

    def _log_drawing(self, d: _RoundDrawing, base: str) -> None:
        rr = self.rr
        if d.whole:
            self._log(base, f"{base}/paths", d.whole.archetype(rr))
        if d.part:
            self._log(
                base,
                f"{base}/partitions",
                d.part.archetype(rr),
                rr.AnyValues(**{k: _column(v) for k, v in d.part_values.items()}),
            )
            self._log(
                base,
                f"{base}/verdicts",
                rr.Points2D(
                    np.array(d.markers, np.float32),
                    colors=np.array(d.marker_colors, np.uint8),
                    radii=[VERDICT_MARKER_RADIUS],
                    labels=d.marker_labels,
                    show_labels=False,
                ),
            )
        if d.dots:
            self._log(
                base,
                f"{base}/modified_steps",
                rr.Points2D(
                    np.concatenate(d.dots),
                    colors=[MODIFIED_STEP_COLOR],
                    radii=[-1.5],
                    labels=d.dot_labels,
                    show_labels=False,
                ),
            )

    def clear_earlier(self, rounds: Sequence[ReplayRound], bases: Sequence[str]) -> None:
        """One round at a time on the ``round`` timeline: every entity of a round (logged
        under ``bases[i]`` for ``rounds[i]``, in round order) is cleared at the next round with
        demonstrations, and its evaluation episodes at the next round with episodes when that
        comes first. The viewer, opening on the last round, shows the last round's
        demonstrations and the final evaluation (a round of episodes only); scrubbing
        ``round`` shows each round alone."""
        with_demos = [rnd.round for rnd in rounds if rnd.demos]
        with_eps = [rnd.round for rnd in rounds if rnd.episodes]
        for rnd, base in zip(rounds, bases, strict=True):
            next_demos = next((r for r in with_demos if r > rnd.round), None)
            next_eps = next((r for r in with_eps if r > rnd.round), None)
            logged = self.logged.pop(base, [])
            evals = [p for p in logged if p.startswith(f"{base}/eval/")]
            eps_first = next_eps is not None and (next_demos is None or next_eps < next_demos)
            if next_eps is not None and eps_first:
                self._clear(next_eps, evals)
                logged = [p for p in logged if p not in evals]
            if next_demos is not None:
                self._clear(next_demos, logged)

    def _clear(self, round: int, paths: Sequence[str]) -> None:
        self.at(round, step=None)  # on `round` only: `step` keeps every round
        for path in paths:
            self.rec.log(path, self.rr.Clear(recursive=False))

    def _log(self, base: str, path: str, *archetypes: Any) -> None:
        """Log ``archetypes`` at ``path``, an entity of the round logged under ``base``."""
        self.logged[base].append(path)
        self.rec.log(path, *archetypes)

    def _send_columns(self, base: str, path: str, **columns: Any) -> None:
        self.logged[base].append(path)
        self.rec.send_columns(path, **columns)

    def episodes(self, rnd: ReplayRound, base: str) -> None:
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
            self._log(
                base,
                f"{path}/paths",
                rr.LineStrips2D(
                    xys,
                    colors=[color],
                    radii=[-0.6],
                    draw_order=EVAL_DRAW_ORDER,
                    labels=[
                        f"{ep.learner} seed {ep.seed}: return {fmt(ep.ret)}" for _, ep in drawn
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
            self._send_columns(
                base,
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


@dataclasses.dataclass
class _RoundDrawing:
    """What :meth:`Replayer.round_geometry` draws of one round, batched: the partitions of
    decided demonstrations (``part``, with their ``AnyValues`` columns), the demonstrations
    nobody decided on (``whole``), the verdict markers and the modified-step dots."""

    part: _Strips = dataclasses.field(default_factory=lambda: _Strips())
    whole: _Strips = dataclasses.field(default_factory=lambda: _Strips())
    part_values: defaultdict[str, list[Any]] = dataclasses.field(
        default_factory=lambda: defaultdict(list)
    )
    markers: list[np.ndarray] = dataclasses.field(default_factory=list)
    marker_colors: list[tuple[int, int, int]] = dataclasses.field(default_factory=list)
    marker_labels: list[str] = dataclasses.field(default_factory=list)
    dots: list[np.ndarray] = dataclasses.field(default_factory=list)
    dot_labels: list[str] = dataclasses.field(default_factory=list)

    def add_demo(
        self,
        demo: Trajectory,
        mod: Modification | None,
        decs: Sequence[PartitionDecision],
        xy: np.ndarray,
    ) -> None:
        if not decs:  # one path, colored by the ground truth
            self.whole.add(
                xy,
                ADVERSARIAL_COLOR if mod is not None else CLEAN_COLOR,
                UNDECIDED_RADIUS,
                f"demo {demo.id}: no decision"
                + (f", {mod.n_steps} modified steps" if mod is not None else ", clean"),
            )
            self._dots(demo, xy, modified_steps(mod, 0, len(demo)))
            return
        for dec in decs:
            start = min(max(dec.start, 0), len(demo))
            stop = min(max(dec.stop, start + 1), len(demo))
            steps = modified_steps(mod, start, stop)  # steps of the drawn states only
            self._partition(demo, dec, xy[start : stop + 1], steps)
            self._dots(demo, xy, steps)

    def _partition(
        self, demo: Trajectory, dec: PartitionDecision, seg: np.ndarray, steps: np.ndarray
    ) -> None:
        """``seg``: the states of steps start..stop-1 and the next one."""
        modified = len(steps) > 0
        self.part.add(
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
            self.part_values[key].append(value)
        self.markers.append(seg[len(seg) // 2])
        self.marker_colors.append(VERDICT_COLORS[dec.verdict])
        self.marker_labels.append(dec.verdict.value)

    def _dots(self, demo: Trajectory, xy: np.ndarray, steps: np.ndarray) -> None:
        if len(steps):
            self.dots.append(xy[steps])
            self.dot_labels += [f"demo {demo.id} step {int(s)}" for s in steps]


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
