"""The cheap part of a replay, written for every match: each match's per-round time series and
its log (decision lines for a shown match, the round outcomes for every match), and the
blueprint, a tab per shown match plus a tab of every match's series."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from components.types import Verdict
from recordings.replay_collect import RoundSummary
from recordings.replay_rounds import (
    ReplayRound,
    decision_line,
    finite,
    modified_steps,
    outcome_line,
)

__all__ = [
    "EVERY_MATCH",
    "LOG_LEVELS",
    "blueprint",
    "send_every_match",
    "send_match_log",
    "send_match_scalars",
]

LOG_LEVELS = {Verdict.ACCEPT_HI: "INFO", Verdict.ACCEPT_MID: "INFO", Verdict.REJECT: "WARN"}

_Series = dict[str, tuple[str, list[int], list[float]]]


def _series(summaries: Sequence[RoundSummary], mpart: str) -> _Series:
    """Every time series of one match: path -> (name, rounds, values), non-finite values
    left out (not plotted)."""
    series: _Series = {}

    def point(path: str, name: str, r: int, value: float) -> None:
        _, rs, vs = series.setdefault(path, (name, [], []))
        if finite(value):
            rs.append(r)
            vs.append(float(value))

    for s in summaries:
        r, out = s.round, s.outcome
        if out is not None:
            point(f"stats/game/{mpart}/sigma_adv", "sigma_adv", r, out.sigma)
            won = 1.0 if out.winner == "expert" else 0.0
            point(f"stats/game/{mpart}/expert_won", "expert won (1) / learner won (0)", r, won)
            point(f"stats/reward/{mpart}/mean_reward", "mean reward", r, out.mean_reward)
        if out is not None or s.n_decisions:
            point(f"stats/occupancy/{mpart}/o_thr", "o_Thr", r, out.o_thr if out else s.o_thr)
            point(f"stats/frechet/{mpart}/f_thr", "f_Thr", r, out.f_thr if out else s.f_thr)
        for i, o in sorted(s.occupancy.items()):
            point(f"stats/occupancy/{mpart}/partition_{i}", f"mean o, partition {i}", r, _mean(o))
        for i, f in sorted(s.frechet.items()):
            point(f"stats/frechet/{mpart}/partition_{i}", f"mean f, partition {i}", r, _mean(f))
    return series


def _mean(values: list[float]) -> float:
    return float(np.mean(values))


def send_match_scalars(rr: Any, stream: Any, summaries: Sequence[RoundSummary], mpart: str) -> None:
    """Each series of the match sent once with ``send_columns`` on ``round``."""
    for path, (name, rs, vs) in _series(summaries, mpart).items():
        stream.log(
            path,
            rr.SeriesLines(names=[name], widths=[1.5]),
            rr.SeriesPoints(names=[name], marker_sizes=[3.0]),
            static=True,
        )
        if rs:
            stream.send_columns(
                path,
                indexes=[rr.TimeColumn("round", sequence=np.array(rs, np.int64))],
                columns=rr.Scalars.columns(scalars=np.array(vs, np.float64)),
            )


def send_match_log(
    rr: Any,
    stream: Any,
    mpart: str,
    summaries: Sequence[RoundSummary],
    rounds: Sequence[ReplayRound] = (),
) -> None:
    """The match's log in one ``send_columns`` call: every decision line of its drawn
    ``rounds`` and every round outcome of its ``summaries``."""
    texts: list[str] = []
    levels: list[str] = []
    at: list[int] = []
    drawn = {rnd.round: rnd for rnd in rounds}
    for r in sorted({s.round for s in summaries} | set(drawn)):
        rnd = drawn.get(r)
        if rnd is not None:
            demo_ids = [d.id for d in rnd.demos]
            for traj_id in demo_ids + sorted(set(rnd.decisions) - set(demo_ids)):
                mod = rnd.mods.get(traj_id)
                for dec in rnd.decisions.get(traj_id, []):
                    modified = len(modified_steps(mod, dec.start, dec.stop)) > 0
                    texts.append(decision_line(dec, modified))
                    levels.append(LOG_LEVELS[dec.verdict])
                    at.append(r)
        out = rnd.outcome if rnd is not None else None
        if out is None:
            out = next((s.outcome for s in summaries if s.round == r), None)
        if out is not None:
            texts.append(outcome_line(out))
            levels.append("INFO")
            at.append(r)
    if not texts:
        return
    stream.send_columns(
        f"log/{mpart}",
        indexes=[
            rr.TimeColumn("round", sequence=np.array(at, np.int64)),
            rr.TimeColumn("step", sequence=np.zeros(len(at), np.int64)),
        ],
        columns=rr.TextLog.columns(text=texts, level=levels),
    )


EVERY_MATCH = "every_match"
"""Entity part of the series and log of every match: ``stats/every_match/game/sigma_adv`` (one
instance per match), ``log/every_match`` (every round outcome)."""


def send_every_match(rr: Any, stream: Any, summaries: dict[str, Sequence[RoundSummary]]) -> None:
    """Each series of every match as one entity of one instance per match (in the order of
    ``summaries``; a round a match did not play is nan) and every round outcome as one log,
    a few chunks whatever the match count."""
    matches = list(summaries)
    by_kind: dict[str, dict[int, list[float]]] = {}
    names: dict[str, str] = {}
    for k, m in enumerate(matches):
        for path, (name, rs, vs) in _series(summaries[m], "\0").items():
            kind = path.removeprefix("stats/").replace("/\0/", "/")
            names.setdefault(kind, name)
            rows = by_kind.setdefault(kind, {})
            for r, v in zip(rs, vs, strict=True):
                rows.setdefault(r, [math.nan] * len(matches))[k] = v
    for kind, rows in by_kind.items():
        path = f"stats/{EVERY_MATCH}/{kind}"
        labels = [f"{names[kind]}, {m or '-'}" for m in matches]
        stream.log(
            path,
            rr.SeriesLines(names=labels, widths=[1.0] * len(matches)),
            static=True,
        )
        if rows:
            rounds = sorted(rows)
            values = np.array([rows[r] for r in rounds], np.float64)
            stream.send_columns(
                path,
                indexes=[rr.TimeColumn("round", sequence=np.array(rounds, np.int64))],
                columns=rr.Scalars.columns(scalars=values.reshape(-1)).partition(
                    np.full(len(rounds), len(matches), np.int64)
                ),
            )
    outs = sorted(
        (s.outcome for ss in summaries.values() for s in ss if s.outcome is not None),
        key=lambda o: (o.round, o.match),
    )
    if outs:
        stream.send_columns(
            f"log/{EVERY_MATCH}",
            indexes=[rr.TimeColumn("round", sequence=np.array([o.round for o in outs], np.int64))],
            columns=rr.TextLog.columns(
                text=[outcome_line(o) for o in outs], level=["INFO"] * len(outs)
            ),
        )


# -- blueprint ------------------------------------------------------------------------------

BOUNDS = {"x_range": [0.0, 20.0], "y_range": [-13.8, -0.5]}
"""The landing area in the 2-D view (world coordinates, y flipped)."""
MAX_TAB_NAME = 48


def _log_view(rr: Any, name: str, origin: str) -> Any:
    rrb = rr.blueprint
    from rerun.blueprint.encodings import TextLogColumn

    return rrb.TextLogView(
        name=name,
        origin=origin,
        columns=rrb.TextLogColumns(
            timeline_columns=["round"],
            text_log_columns=[TextLogColumn("EntityPath", visible=False), "LogLevel", "Body"],
        ),
    )


def _match_tab(rr: Any, match: str, mpart: str) -> Any:
    """One match: its paths over the landing area, its series and its decision log."""
    rrb = rr.blueprint
    name = match if len(match) <= MAX_TAB_NAME else match[: MAX_TAB_NAME - 3] + "..."
    return rrb.Horizontal(
        rrb.Spatial2DView(
            name=f"match {name} (world coordinates)",
            origin="/",
            contents=["+ /landing_area/**", f"+ /match/{mpart}/**"],
            visual_bounds=rrb.VisualBounds2D(**BOUNDS),
            background=[20, 20, 28],
        ),
        rrb.Vertical(
            rrb.TimeSeriesView(name="sigma_adv, expert won", origin=f"/stats/game/{mpart}"),
            rrb.TimeSeriesView(name="o per partition vs o_Thr", origin=f"/stats/occupancy/{mpart}"),
            rrb.TimeSeriesView(name="f per partition vs f_Thr", origin=f"/stats/frechet/{mpart}"),
            rrb.TimeSeriesView(name="mean reward", origin=f"/stats/reward/{mpart}"),
        ),
        _log_view(rr, "decisions", f"/log/{mpart}"),
        column_shares=[3, 2, 2],
        name=name or "(no match id)",
    )


def _overview_tab(rr: Any, n_matches: int) -> Any:
    """Every match's series, a line each, and every round outcome."""
    rrb = rr.blueprint
    every = f"{n_matches} match{'es' if n_matches != 1 else ''}"
    root = f"/stats/{EVERY_MATCH}"

    def view(name: str, kind: str) -> Any:
        return rrb.TimeSeriesView(name=f"{name}, {every}", origin=f"{root}/{kind}")

    return rrb.Horizontal(
        rrb.Vertical(
            view("sigma_adv", "game/sigma_adv"),
            view("expert won (1) / learner won (0)", "game/expert_won"),
            view("mean reward", "reward/mean_reward"),
        ),
        rrb.Vertical(view("o_Thr", "occupancy/o_thr"), view("f_Thr", "frechet/f_thr")),
        _log_view(rr, f"round outcomes, {every}", f"/log/{EVERY_MATCH}"),
        column_shares=[2, 2, 3],
        name=f"every match ({every})",
    )


def blueprint(rr: Any, parts: dict[str, str], shown: Sequence[str]) -> Any:
    """A tab per shown match (the first one active), then a tab of every match's series:
    one match's paths at a time, never all of them on top of each other."""
    rrb = rr.blueprint
    tabs = [_match_tab(rr, m, parts[m]) for m in shown]
    tabs.append(_overview_tab(rr, len(parts)))
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=0),
        rrb.TimePanel(timeline="round", state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=False,
    )
