"""``lfd-arena replay``'s default: every match's series and outcomes plus ONE match's paths,
``--match M`` for another match, ``--all`` for every match's (issue 32).

Real parts only: small real recordings written with ``RecordingWriter`` (the factories of
:mod:`tests.recordings.factories`), real ``.rrd`` files written by the replay, accepted by the
real ``rerun rrd verify`` and read back with Rerun's own reader (``rerun.chunk.RrdReader``),
recording and blueprint alike.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rerun")
from rerun.chunk import RrdReader

from components.types import PartitionDecision, RoundOutcome, Verdict
from harness.cli import main as cli_main
from recordings import replay
from recordings.errors import RecordingError
from recordings.records import EvalEpisode, MatchEvent
from recordings.writer import RecordingWriter
from tests.recordings.factories import make_traj

MATCHES = ("m0", "m1", "m2")


def _rerun_verify(rrd: Path) -> None:
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        pytest.skip("no rerun CLI (it comes with rerun-sdk)")
    out = subprocess.run(
        [exe, "rrd", "verify", str(rrd)],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, RERUN_ANALYTICS="false"),
    )
    assert out.returncode == 0, (out.stdout + out.stderr)[-2000:]
    assert "verified without error" in out.stdout + out.stderr


def _entities(rrd: Path) -> dict[str, list[Any]]:
    """The recording's chunks by entity path."""
    chunks: defaultdict[str, list[Any]] = defaultdict(list)
    for chunk in RrdReader(rrd).stream():
        chunks[chunk.entity_path].append(chunk)
    return dict(chunks)


def _drawn(rrd: Path) -> set[str]:
    """The matches with path entities (``/match/M/round/...``) in ``rrd``."""
    return {p.split("/")[2] for p in _entities(rrd) if p.startswith("/match/") and "/round/" in p}


def _blueprint(rrd: Path) -> list[dict[str, Any]]:
    """The blueprint's rows (one dict per chunk row, entity path under ``_path``)."""
    reader = RrdReader(rrd)
    (bp,) = reader.blueprints()
    rows = []
    for chunk in reader.stream(store=bp):
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if "RowId" not in n and "time" not in n.lower()]
        for row in batch.select(names).to_pylist():
            rows.append({"_path": chunk.entity_path, **row})
    return rows


def _views(rrd: Path, kind: str) -> list[dict[str, Any]]:
    """The blueprint's views of class ``kind`` ("2D", "TimeSeries", "TextLog"), each with
    its content query under ``query``."""
    rows = _blueprint(rrd)
    queries = {
        r["_path"].removesuffix("/ViewContents"): r["ViewContents:query"]
        for r in rows
        if r.get("ViewContents:query")
    }
    views = [r for r in rows if (r.get("ViewBlueprint:class_identifier") or [None])[0] == kind]
    for v in views:
        v["query"] = queries.get(v["_path"], [])
    return views


def _tabs(rrd: Path) -> list[str]:
    """The names of the root tab container's tabs, in order."""
    rows = _blueprint(rrd)
    by_path = {r["_path"]: r for r in rows}
    (tabs,) = [r for r in rows if r.get("ContainerBlueprint:container_kind") == [1]]
    return [
        by_path["/" + child]["ContainerBlueprint:display_name"][0]
        for child in tabs["ContainerBlueprint:contents"]
    ]


@pytest.fixture
def three(sample_run) -> Path:
    return sample_run(matches=MATCHES, rounds=2, demos=4).path


def test_default_draws_the_first_match_and_every_match_s_series(three, tmp_path):
    res = replay.write_replay(three, tmp_path / "d.rrd", progress=False)
    _rerun_verify(res.path)
    assert res.shown == ["m0"] and res.matches == list(MATCHES)
    assert _drawn(res.path) == {"m0"}
    ents = _entities(res.path)
    # the drawn match's own series and log; every match's as one entity, a line per match
    assert "/stats/game/m0/sigma_adv" in ents and "/log/m0" in ents
    assert not any(p.startswith(("/stats/game/m1", "/log/m1", "/match/m1")) for p in ents)
    (chunk,) = [c for c in ents["/stats/every_match/game/sigma_adv"] if not c.is_static]
    values = chunk.to_record_batch().column("Scalars:scalars").to_pylist()
    assert [len(v) for v in values] == [len(MATCHES)] * 2  # rounds 0 and 1, a value a match
    (log,) = ents["/log/every_match"]
    lines = log.to_record_batch().column("TextLog:text").to_pylist()
    assert sorted(line[0].split(" round")[0] for line in lines) == sorted(
        [f"match {m}" for m in MATCHES] * 2
    )
    assert "m0" in res.text() and "--all" in res.text()


def test_blueprint_shows_one_match_at_a_time(three, tmp_path):
    default = replay.replay_to_rrd(three, tmp_path / "d.rrd", progress=False)
    (view,) = _views(default, "2D")
    assert view["query"] == ["+ /landing_area/**", "+ /match/m0/**"]
    assert _tabs(default) == ["m0", f"every match ({len(MATCHES)} matches)"]

    everything = replay.replay_to_rrd(three, tmp_path / "a.rrd", all_matches=True, progress=False)
    views = _views(everything, "2D")
    assert [v["query"][1:] for v in views] and sorted(v["query"][1] for v in views) == [
        f"+ /match/{m}/**" for m in MATCHES
    ]  # one 2-D view per match, each drawing its match alone
    assert _tabs(everything)[:-1] == list(MATCHES)


def test_all_draws_every_match_and_match_picks_one(three, tmp_path):
    everything = replay.replay_to_rrd(three, tmp_path / "a.rrd", all_matches=True, progress=False)
    _rerun_verify(everything)
    assert _drawn(everything) == set(MATCHES)
    one = replay.replay_to_rrd(three, tmp_path / "m2.rrd", match="m2", progress=False)
    _rerun_verify(one)
    assert _drawn(one) == {"m2"}
    # the drawn match's entities are those --all writes for it
    mine = {p for p in _entities(everything) if p.startswith("/match/m2/")}
    assert {p for p in _entities(one) if p.startswith("/match/")} == mine | {"/match/m2"}


def _interleaved(path: Path, *, demos: bool = True, idle: bool = False) -> None:
    """Matches b and a started in that order, a playing its round first (as Ray's parallel
    matches do), with decisions, outcomes and evaluation episodes; ``demos=False`` leaves
    the demonstrations out, ``idle=True`` adds a match ``idle`` that starts and plays no
    round."""
    rng = np.random.default_rng(3)
    with RecordingWriter(path, config={"test": "interleaved"}) as w:
        for m in ("b", "a", "idle") if idle else ("b", "a"):
            w.write_match_event(MatchEvent(match=m, event="start", expert="e", learner="l", seed=1))
        for m in ("a", "b"):
            traj = make_traj(rng, 1)
            if demos:
                w.write_demo(traj, match=m, round=0)
            w.write_decision(
                PartitionDecision(
                    round=0,
                    traj_id=1,
                    partition=0,
                    start=0,
                    stop=len(traj),
                    occupancy=0.5,
                    frechet=1.0,
                    o_thr=0.5,
                    f_thr=2.0,
                    verdict=Verdict.ACCEPT_HI,
                    beta=1.0,
                    match=m,
                )
            )
            x = np.linspace(-0.5, 0.5, 9, dtype=np.float32)
            w.write_eval_episode(
                EvalEpisode(match=m, round=0, learner="l", seed=1, ret=1.0, length=8, x=x, y=x)
            )
            w.write_round(RoundOutcome(m, 0, 0.5, 0.5, 2.0, 1, 0, 0, "learner", 1.0))


@pytest.mark.parametrize("demos", [True, False])
def test_the_default_match_is_the_first_to_play(tmp_path, demos):
    src = tmp_path / "run.mcap"
    _interleaved(src, demos=demos)
    res = replay.write_replay(src, progress=False)
    # with demonstrations, the first to play a round (not the first started, nor the first
    # by name); without any, the first match met
    assert res.shown == (["a"] if demos else ["b"])
    assert _drawn(res.path) == set(res.shown)
    assert res.matches == ["b", "a"]


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli_main(["replay", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "extra, says",
    [
        (("--match", "nope"), "no match 'nope' in the recording (its matches: 'm0', 'm1', 'm2'"),
        (("--match", "m0", "--all"), "--match and --all exclude each other"),
        (("--match", "m0", "--round", "7"), "nothing to replay for match m0, round 7"),
    ],
)
def test_cli_bad_selection_is_one_line_exit_2_and_no_file(three, tmp_path, capsys, extra, says):
    out = tmp_path / "bad.rrd"
    code, stdout, err = _cli(capsys, str(three), "--out", str(out), *extra)
    assert code == 2 and stdout == ""
    assert err.startswith("lfd-arena: error: ") and err.count("\n") == 1, err
    assert says in err
    assert not out.exists()
    assert list(tmp_path.glob("*.partial")) == []


def test_cli_default_all_and_match(three, tmp_path, capsys):
    code, stdout, _ = _cli(capsys, str(three), "--out", str(tmp_path / "d.rrd"))
    assert code == 0 and "paths of match m0 (1 of 3: --match M for another" in stdout
    code, stdout, _ = _cli(capsys, str(three), "--out", str(tmp_path / "a.rrd"), "--all", "-q")
    assert code == 0 and stdout == "" and _drawn(tmp_path / "a.rrd") == set(MATCHES)
    code, _, _ = _cli(capsys, str(three), "--out", str(tmp_path / "m1.rrd"), "--match", "m1")
    assert code == 0 and _drawn(tmp_path / "m1.rrd") == {"m1"}


def test_a_match_with_nothing_to_draw_is_an_error(tmp_path):
    """A match that started and played no round (``--match`` names it): nothing to replay,
    though the other matches have series."""
    src = tmp_path / "run.mcap"
    _interleaved(src, idle=True)
    assert replay.write_replay(src, tmp_path / "a.rrd", all_matches=True).shown == ["a", "b"]
    with pytest.raises(RecordingError, match="nothing to replay for match idle"):
        replay.write_replay(src, tmp_path / "x.rrd", match="idle")
    assert not (tmp_path / "x.rrd").exists()


def test_selection_refuses_match_with_all():
    with pytest.raises(RecordingError, match="exclude each other"):
        replay.Selection(match="m0", all_matches=True)  # type: ignore[attr-defined]
