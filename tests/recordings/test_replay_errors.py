"""``recordings.replay``: its filters, its safety and its errors, and demonstrations without
decisions, on the small real recording of :mod:`tests.recordings.test_replay`
(:func:`~tests.recordings.test_replay.write_run`) and on recordings of their own.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("rerun")
from rerun.chunk import RrdReader

from components.types import Modification
from harness.cli import main as cli_main
from recordings import replay, replay_scene
from recordings.errors import RecordingError
from recordings.writer import RecordingWriter
from tests.recordings.test_replay import (
    MATCH,
    MPART,
    _demo,
    _load,
    _one,
    _partitions,
    _rgb,
    _series,
    _world,
    write_run,
)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return write_run(tmp_path_factory.mktemp("replay_errors"))


# -- filters, safety, errors ---------------------------------------------------------------


def test_filters_select_round_and_trajectory(run, tmp_path):
    out = replay.replay_to_rrd(run["mcap"], tmp_path / "r2.rrd", round=2, progress=False)
    rows = _load(out)
    assert not any("/round/1/" in p for p in rows)
    assert (20, 2) in _partitions(rows, 2)
    assert set(_series(rows, f"/stats/game/{MPART}/sigma_adv")) == {2}

    out = replay.replay_to_rrd(run["mcap"], tmp_path / "t10.rrd", trajectory=10, progress=False)
    rows = _load(out)
    assert [p for p in rows if p.endswith("/partitions")] == [f"/match/{MPART}/round/1/partitions"]
    assert {traj_id for traj_id, _ in _partitions(rows, 1)} == {10}
    assert _one(rows, f"/match/{MPART}/round/1/demos")["traj_id"] == [10]

    with pytest.raises(RecordingError, match="no match 'nope' in the recording"):
        replay.replay_to_rrd(run["mcap"], tmp_path / "none.rrd", match="nope")
    assert not (tmp_path / "none.rrd").exists()
    with pytest.raises(RecordingError, match="nothing to replay for match m/0 x, round 9"):
        replay.replay_to_rrd(run["mcap"], tmp_path / "none.rrd", match=MATCH, round=9)
    assert not (tmp_path / "none.rrd").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".partial")] == []


def test_spawn_without_display_is_a_one_line_error(run, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="no display") as info:
        replay.replay_to_rrd(run["mcap"], tmp_path / "s.rrd", spawn=True)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "s.rrd").exists()


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli_main(["replay", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_writes_and_refuses_to_overwrite(run, tmp_path, capsys):
    out = tmp_path / "cli.rrd"
    code, stdout, _ = _cli(capsys, str(run["mcap"]), "--out", str(out), "-q")
    assert code == 0 and out.is_file() and stdout == ""
    out.write_bytes(b"keep me")
    code, _, err = _cli(capsys, str(run["mcap"]), "--out", str(out), "-q")
    assert code == 2
    assert err.startswith("lfd-arena: error: ") and err.count("\n") == 1
    assert "--overwrite" in err
    assert out.read_bytes() == b"keep me"
    code, stdout, _ = _cli(capsys, str(run["mcap"]), "--out", str(out), "--overwrite")
    assert code == 0 and "wrote" in stdout
    assert RrdReader(out).recordings()


@pytest.mark.parametrize("kind", ["missing", "not-mcap", "truncated"])
def test_cli_bad_input_is_one_line_and_exit_2(run, tmp_path, capsys, kind):
    src = tmp_path / "bad.mcap"
    if kind == "not-mcap":
        src.write_text("hello, not an mcap file\n")
    elif kind == "truncated":
        src.write_bytes(run["mcap"].read_bytes()[:2000])
    code, _, err = _cli(capsys, str(src), "--out", str(tmp_path / "bad.rrd"))
    assert code == 2
    assert err.startswith("lfd-arena: error: ") and err.count("\n") == 1, err
    assert str(src) in err
    assert not (tmp_path / "bad.rrd").exists()


def test_demonstrations_without_decisions_are_whole_paths_colored_by_ground_truth(tmp_path):
    """A round like a sweep point of the ``no-defence`` variant alone (plain BC): demonstrations,
    one of them modified, and no decision."""
    mcap = tmp_path / "undecided.mcap"
    modified = {1: [2, 7], 2: []}
    demos = {i: _demo(i, seed=0) for i in modified}
    with RecordingWriter(mcap, config={"test": "undecided"}) as w:
        for traj_id, demo in demos.items():
            w.write_demo(demo, match="nd", round=1)
            if steps := modified[traj_id]:
                w.write_modification(
                    Modification(
                        traj_id=traj_id,
                        attack="reward-gradient",
                        steps=steps,
                        src_steps=[-1] * len(steps),
                        old_acts=demo.acts[steps],
                        new_acts=(demo.acts[steps] + 1) % 4,
                        sigma=0.5,
                        n_flips=len(steps),
                        cost=1.0,
                    ),
                    match="nd",
                    round=1,
                )
    rows = _load(replay.replay_to_rrd(mcap, progress=False))
    assert "/match/nd/round/1/partitions" not in rows
    assert "/match/nd/round/1/verdicts" not in rows
    paths = _one(rows, "/match/nd/round/1/paths")
    assert [_rgb(c) for c in paths["LineStrips2D:colors"]] == [
        replay_scene.ADVERSARIAL_COLOR,
        replay_scene.CLEAN_COLOR,
    ]
    assert paths["LineStrips2D:radii"] == [replay_scene.UNDECIDED_RADIUS] * 2
    for strip, demo in zip(paths["LineStrips2D:strips"], demos.values(), strict=True):
        np.testing.assert_allclose(strip, _world(demo.obs[:, 0], demo.obs[:, 1]), rtol=1e-5)
    dots = _one(rows, "/match/nd/round/1/modified_steps")
    xy = _world(demos[1].obs[:, 0], demos[1].obs[:, 1])
    np.testing.assert_allclose(dots["Points2D:positions"], xy[[2, 7]], rtol=1e-5)
    assert dots["Points2D:labels"] == ["demo 1 step 2", "demo 1 step 7"]
