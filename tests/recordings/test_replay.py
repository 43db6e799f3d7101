"""``recordings.replay``: an MCAP recording replayed into a Rerun ``.rrd`` and read back with
Rerun's own reader (``rerun.chunk.RrdReader``), checked against the records we wrote.

No mocks: a small real recording is written with ``RecordingWriter`` from hand-made records
(two rounds of three demonstrations cut into three partitions each, some modified, all three
verdicts, evaluation episodes), replayed once per module, and every drawn element is
compared with the ground truth computed here, independently of the replay code.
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

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from components.env import obs_to_world, terrain  # noqa: E402
from components.types import (  # noqa: E402
    EvalEpisode,
    MatchEvent,
    Modification,
    PartitionDecision,
    RoundOutcome,
    Trajectory,
    Verdict,
)
from recordings import replay, replay_scene  # noqa: E402
from recordings.reader import open_recording  # noqa: E402
from recordings.writer import RecordingWriter  # noqa: E402

MATCH = "m/0 x"  # a slash and a space: must be sanitised for entity paths
MPART = "m_0_x"
T = 30  # steps per demonstration
N = 3  # partitions per demonstration
BOUNDS = [(0, 10), (10, 20), (20, 30)]
# round -> demo id -> modified steps (empty: a clean demonstration)
MODIFIED = {
    1: {10: [3, 4, 25], 11: [], 12: [15]},
    2: {20: [29], 21: [], 22: []},
}
VERDICT_CYCLE = [Verdict.ACCEPT_HI, Verdict.ACCEPT_MID, Verdict.REJECT]
OUTCOMES = {
    1: dict(sigma=0.25, o_thr=0.3, f_thr=6.5, winner="expert", mean_reward=-42.5),
    2: dict(sigma=0.75, o_thr=0.2, f_thr=5.0, winner="learner", mean_reward=180.25),
}
EVAL_LENGTHS = {1: [12, 7], 2: [9]}


def _demo(traj_id: int, seed: int) -> Trajectory:
    k = np.arange(T + 1, dtype=np.float32)
    obs = np.zeros((T + 1, 8), np.float32)
    obs[:, 0] = -0.5 + k / T + 0.01 * (traj_id % 7)  # normalised x: left to right
    obs[:, 1] = 1.4 * (1 - k / T) ** 2  # normalised y: down to the pad
    return Trajectory(
        obs=obs,
        acts=np.arange(T) % 4,
        rews=np.ones(T, np.float32),
        id=traj_id,
        seed=seed,
        source="heuristic",
    )


def _verdict(traj_id: int, partition: int) -> Verdict:
    return VERDICT_CYCLE[(traj_id + partition) % 3]


def _occupancy(traj_id: int, partition: int) -> float:
    return round(0.05 * (traj_id % 10 + 1) + 0.1 * partition, 6)


def _frechet(traj_id: int, partition: int) -> float:
    return round(4.0 + 0.5 * partition + 0.1 * (traj_id % 10), 6)


def _write_round(
    w: RecordingWriter, r: int, demo_mods: dict[int, list[int]]
) -> dict[tuple[int, int], Trajectory]:
    """Round ``r`` of the module's recording: its demonstrations, modifications, decisions,
    evaluation episodes and outcome. Returns the demonstrations by (round, id)."""
    demos: dict[tuple[int, int], Trajectory] = {}
    for traj_id, steps in demo_mods.items():
        demo = _demo(traj_id, seed=traj_id % 2)
        demos[(r, traj_id)] = demo
        w.write_demo(demo, match=MATCH, round=r)
        if steps:
            k = len(steps)
            w.write_modification(
                Modification(
                    traj_id=traj_id,
                    attack="reward-gradient",
                    steps=steps,
                    src_steps=[-1] * k,
                    old_acts=demo.acts[steps],
                    new_acts=(demo.acts[steps] + 1) % 4,
                    sigma=OUTCOMES[r]["sigma"],
                    n_flips=k,
                    cost=float(k),
                ),
                match=MATCH,
                round=r,
            )
        for i, (start, stop) in enumerate(BOUNDS):
            verdict = _verdict(traj_id, i)
            w.write_decision(
                PartitionDecision(
                    round=r,
                    traj_id=traj_id,
                    partition=i,
                    start=start,
                    stop=stop,
                    occupancy=_occupancy(traj_id, i),
                    frechet=_frechet(traj_id, i),
                    o_thr=OUTCOMES[r]["o_thr"],
                    f_thr=OUTCOMES[r]["f_thr"],
                    verdict=verdict,
                    beta=0.0 if verdict is Verdict.REJECT else 1.0,
                    match=MATCH,
                )
            )
    for k, length in enumerate(EVAL_LENGTHS[r]):
        p = np.arange(length + 1, dtype=np.float32)
        w.write_eval_episode(
            EvalEpisode(
                match=MATCH,
                round=r,
                learner="defended",
                seed=100 + k,
                ret=10.0 * k,
                length=length,
                x=0.02 * p,
                y=1.0 - p / (length + 1),
            )
        )
    o = OUTCOMES[r]
    w.write_round(
        RoundOutcome(
            match=MATCH,
            round=r,
            sigma=o["sigma"],
            o_thr=o["o_thr"],
            f_thr=o["f_thr"],
            n_demos=3,
            n_modified=sum(bool(s) for s in demo_mods.values()),
            n_modified_accepted=1,
            winner=o["winner"],
            mean_reward=o["mean_reward"],
        )
    )
    return demos


def write_run(root: Path) -> dict[str, Any]:
    """The module's recording ``root/run.mcap`` and its default replay ``root/run.rrd``:
    ``mcap``, ``rrd``, ``demos`` (by (round, id)) and ``rows`` (:func:`_load`)."""
    mcap = root / "run.mcap"
    demos: dict[tuple[int, int], Trajectory] = {}
    with RecordingWriter(mcap, config={"test": "replay", "n_partitions": N}) as w:
        w.write_match_event(
            MatchEvent(match=MATCH, event="start", expert="a", learner="defended", seed=1)
        )
        for r, demo_mods in MODIFIED.items():
            demos.update(_write_round(w, r, demo_mods))
        w.write_match_event(
            MatchEvent(
                match=MATCH, event="end", expert="a", learner="defended", seed=1, status="ok"
            )
        )
    rrd = replay.replay_to_rrd(mcap, progress=False)
    return {"mcap": mcap, "rrd": rrd, "demos": demos, "rows": _load(rrd)}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return write_run(tmp_path_factory.mktemp("replay"))


CLEAR = "#clear"
"""Key suffix of an entity's ``Clear`` rows in :func:`_load`'s result."""


def _load(path: Path) -> dict[str, list[dict[str, Any]]]:
    """Every row of the recording store, by entity path (static rows get ``_static``); the
    rows of a ``Clear`` go under ``PATH#clear``."""
    rows: defaultdict[str, list[dict[str, Any]]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        for row in chunk.to_record_batch().to_pylist():
            row.pop("rerun.controls.RowId", None)
            row["_static"] = chunk.is_static
            key = chunk.entity_path + (CLEAR if "Clear:is_recursive" in row else "")
            rows[key].append(row)
    return dict(rows)


def _rgb(packed: int) -> tuple[int, int, int]:
    return (packed >> 24) & 0xFF, (packed >> 16) & 0xFF, (packed >> 8) & 0xFF


def _world(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    wx, wy = obs_to_world(np.asarray(x, np.float64), np.asarray(y, np.float64))
    return np.column_stack([wx, wy])


def _one(rows: dict[str, list[dict[str, Any]]], path: str) -> dict[str, Any]:
    assert path in rows, f"missing entity {path}"
    assert len(rows[path]) == 1, f"{path}: {len(rows[path])} rows"
    return rows[path][0]


def _truth_modified(r: int, traj_id: int, start: int, stop: int) -> list[int]:
    return [s for s in MODIFIED[r][traj_id] if start <= s < stop]


# -- the file ------------------------------------------------------------------------------


def test_default_output_next_to_the_recording_and_no_temporary_left(run):
    assert run["rrd"] == run["mcap"].with_suffix(".rrd")
    assert run["rrd"].stat().st_size > 0
    assert sorted(p.name for p in run["rrd"].parent.iterdir()) == ["run.mcap", "run.rrd"]


def test_one_recording_with_an_id_derived_from_the_run_and_a_blueprint(run, tmp_path):
    reader = RrdReader(run["rrd"])
    recs = reader.recordings()
    assert len(recs) == 1
    assert recs[0].application_id == "lfd-arena"
    with open_recording(run["mcap"]) as rec:
        expected = replay.recording_id_for(rec)
    assert recs[0].recording_id == expected
    assert len(reader.blueprints()) == 1
    # the id depends on the run, not on chance or on where the file is: a copy keeps it
    copy = tmp_path / "copy.mcap"
    shutil.copy(run["mcap"], copy)
    again = replay.replay_to_rrd(copy, progress=False)
    assert RrdReader(again).recordings()[0].recording_id == expected


def test_rerun_rrd_verify_accepts_the_file(run):
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        pytest.skip("no rerun CLI")
    out = subprocess.run(
        [exe, "rrd", "verify", str(run["rrd"])],
        capture_output=True,
        text=True,
        timeout=60,
        env=dict(os.environ, RERUN_ANALYTICS="false"),
    )
    assert out.returncode == 0, out.stderr[-2000:]


# -- the 2-D view --------------------------------------------------------------------------


def _partitions(rows: dict[str, list[dict[str, Any]]], r: int) -> dict[tuple[int, int], dict]:
    """The partitions of round ``r``, one batched ``LineStrips2D`` row: by (demo, partition),
    each strip with its own color, radius, label and ``AnyValues``."""
    row = _one(rows, f"/match/{MPART}/round/{r}/partitions")
    assert row["round"] == r and row["step"] == 0
    n = len(row["LineStrips2D:strips"])
    per_strip = [k for k, v in row.items() if isinstance(v, list) and len(v) == n]
    out = {}
    for j in range(n):
        item = {k: row[k][j] for k in per_strip}
        key = (item["traj_id"], item["partition"])
        assert key not in out, f"partition {key} drawn twice"
        out[key] = item
    return out


def test_one_path_per_demonstration_and_partition(run):
    rows = run["rows"]
    assert not any("/demo/" in p for p in rows), "no entity per demonstration any more"
    for r, mods in MODIFIED.items():
        parts = _partitions(rows, r)
        assert set(parts) == {(traj_id, i) for traj_id in mods for i in range(N)}
        for traj_id in mods:
            demo = run["demos"][(r, traj_id)]
            xy = _world(demo.obs[:, 0], demo.obs[:, 1])
            for i, (start, stop) in enumerate(BOUNDS):
                item = parts[(traj_id, i)]
                # the states of the partition's steps and the one after: the pieces join up
                np.testing.assert_allclose(
                    np.array(item["LineStrips2D:strips"]), xy[start : stop + 1], rtol=1e-5
                )
                assert (item["start"], item["stop"]) == (start, stop)
                assert item["occupancy"] == pytest.approx(_occupancy(traj_id, i))
                assert item["frechet"] == pytest.approx(_frechet(traj_id, i))
                assert item["LineStrips2D:labels"] == (
                    f"demo {traj_id} partition {i}: {_verdict(traj_id, i).value}"
                )
    demos = _one(rows, f"/match/{MPART}/round/1/demos")
    assert demos["traj_id"] == [10, 11, 12]
    assert demos["modified"] == [True, False, True]
    assert demos["n_modified_steps"] == [3, 0, 1]
    assert demos["n_steps"] == [T, T, T]


def test_partition_colors_match_the_ground_truth(run):
    rows = run["rows"]
    seen = set()
    for r, mods in MODIFIED.items():
        parts = _partitions(rows, r)
        for traj_id in mods:
            for i, (start, stop) in enumerate(BOUNDS):
                item = parts[(traj_id, i)]
                rgb = _rgb(item["LineStrips2D:colors"])
                modified = bool(_truth_modified(r, traj_id, start, stop))
                seen.add(modified)
                if modified:
                    assert rgb == replay_scene.ADVERSARIAL_COLOR
                    assert rgb[0] > 150 > rgb[1], f"{traj_id}/{i} should be red, is {rgb}"
                else:
                    assert rgb == replay_scene.CLEAN_COLOR
                    assert rgb[1] > 150 > rgb[0], f"{traj_id}/{i} should be green, is {rgb}"
                assert item["modified"] == modified
                assert item["n_modified_steps"] == len(_truth_modified(r, traj_id, start, stop))
    assert seen == {True, False}


def test_modified_steps_are_red_dots_at_the_overwritten_states(run):
    rows = run["rows"]
    for r, mods in MODIFIED.items():
        want_xy, want_labels = [], []
        for traj_id, steps in mods.items():
            demo = run["demos"][(r, traj_id)]
            xy = _world(demo.obs[:, 0], demo.obs[:, 1])
            want_xy += [xy[s] for s in sorted(steps)]
            want_labels += [f"demo {traj_id} step {s}" for s in sorted(steps)]
        row = _one(rows, f"/match/{MPART}/round/{r}/modified_steps")
        assert row["Points2D:labels"] == want_labels
        np.testing.assert_allclose(np.array(row["Points2D:positions"]), want_xy, rtol=1e-5)
        assert all(_rgb(c)[0] > 200 and _rgb(c)[1] < 160 for c in row["Points2D:colors"])


def test_verdicts_set_line_width_and_have_their_own_marker(run):
    rows = run["rows"]
    width: dict[Verdict, float] = {}
    seen = set()
    marker_colors = set()
    for r in MODIFIED:
        parts = _partitions(rows, r)
        markers = _one(rows, f"/match/{MPART}/round/{r}/verdicts")
        assert len(markers["Points2D:positions"]) == len(parts)  # one marker per partition
        for j, ((traj_id, i), item) in enumerate(parts.items()):
            verdict = _verdict(traj_id, i)
            seen.add(verdict)
            radius = abs(item["LineStrips2D:radii"])
            width.setdefault(verdict, radius)
            assert radius == width[verdict]
            assert item["verdict"] == verdict.value
            # marker j belongs to strip j: its verdict, its color, on its partition
            assert markers["Points2D:labels"][j] == verdict.value
            color = _rgb(markers["Points2D:colors"][j])
            assert color == replay_scene.VERDICT_COLORS[verdict]
            marker_colors.add(color)
            pos = markers["Points2D:positions"][j]
            assert any(np.allclose(pos, p) for p in item["LineStrips2D:strips"]), "marker off"
    assert seen == set(Verdict)
    assert width[Verdict.ACCEPT_HI] > width[Verdict.ACCEPT_MID] > width[Verdict.REJECT] > 0
    assert len(marker_colors) == 3, "one marker color per verdict"


def test_one_round_at_a_time_on_the_round_timeline(run):
    """Round 1's entities are cleared at round 2 (on ``round`` only: ``step`` keeps every
    round); round 2's, the last, never are."""
    rows = run["rows"]
    base = f"/match/{MPART}/round"
    cleared = {p.removesuffix(CLEAR): r for p, r in rows.items() if p.endswith(CLEAR)}
    drawn = {p for p in rows if not p.endswith(CLEAR)}
    assert set(cleared) == {p for p in drawn if p.startswith(f"{base}/1/")}
    assert {p for p in drawn if p.startswith(f"{base}/2/")}  # drawn, never cleared
    for path, clears in cleared.items():
        assert [(c["round"], c.get("step")) for c in clears] == [(2, None)], path


def test_landing_area_in_world_coordinates(run):
    rows = run["rows"]
    geo = terrain(0)
    pad = _one(rows, "/landing_area/pad")
    assert pad["_static"]
    (strip,) = pad["LineStrips2D:strips"]
    np.testing.assert_allclose(
        strip, [[geo["pad_x1"], geo["pad_y"]], [geo["pad_x2"], geo["pad_y"]]], rtol=1e-6
    )
    ground = _one(rows, "/landing_area/ground")  # one strip per reset seed of the demos
    assert ground["_static"]
    assert ground["LineStrips2D:labels"] == ["ground of seed 0", "ground of seed 1"]
    for seed, strip in zip((0, 1), ground["LineStrips2D:strips"], strict=True):
        geo = terrain(seed)
        np.testing.assert_allclose(
            strip, np.column_stack([geo["ground_x"], geo["ground_y"]]), rtol=1e-5
        )


def test_eval_episodes_animated_on_the_step_timeline(run):
    rows = run["rows"]
    for r, lengths in EVAL_LENGTHS.items():
        base = f"/match/{MPART}/round/{r}/eval/defended"
        xys = []
        for length in lengths:
            p = np.arange(length + 1, dtype=np.float32)
            xys.append(_world(0.02 * p, 1.0 - p / (length + 1)))
        paths = _one(rows, f"{base}/paths")  # all episodes of the round, one strip each
        assert len(paths["LineStrips2D:strips"]) == len(lengths)
        for strip, xy in zip(paths["LineStrips2D:strips"], xys, strict=True):
            np.testing.assert_allclose(strip, xy, rtol=1e-5)
        assert paths["episode"] == list(range(len(lengths)))
        assert paths["length"] == lengths
        # one row per step; instance k is episode k, which stays where it ended
        lander = sorted(rows[f"{base}/lander"], key=lambda row: row["step"])
        n = max(lengths) + 1
        assert [row["step"] for row in lander] == list(range(n))
        assert {row["round"] for row in lander} == {r}
        for row in lander:
            got = np.array(row["Points2D:positions"])
            want = [xy[min(row["step"], len(xy) - 1)] for xy in xys]
            np.testing.assert_allclose(got, want, rtol=1e-5)


# -- scalars and the log -------------------------------------------------------------------


def _series(rows: dict[str, list[dict[str, Any]]], path: str) -> dict[int, float]:
    assert path in rows, f"missing series {path}"
    values = [row for row in rows[path] if not row["_static"]]
    assert all("step" not in row for row in values), f"{path}: scalars belong on `round` only"
    return {row["round"]: row["Scalars:scalars"][0] for row in values}


def test_round_scalars(run):
    rows = run["rows"]
    s = f"/stats/game/{MPART}"
    assert _series(rows, f"{s}/sigma_adv") == {r: o["sigma"] for r, o in OUTCOMES.items()}
    assert _series(rows, f"{s}/expert_won") == {1: 1.0, 2: 0.0}
    assert _series(rows, f"/stats/reward/{MPART}/mean_reward") == {
        r: o["mean_reward"] for r, o in OUTCOMES.items()
    }
    assert _series(rows, f"/stats/occupancy/{MPART}/o_thr") == {
        r: o["o_thr"] for r, o in OUTCOMES.items()
    }
    assert _series(rows, f"/stats/frechet/{MPART}/f_thr") == {
        r: o["f_thr"] for r, o in OUTCOMES.items()
    }


def test_partition_distance_scalars_are_means_per_partition_index(run):
    rows = run["rows"]
    for i in range(N):
        o = _series(rows, f"/stats/occupancy/{MPART}/partition_{i}")
        f = _series(rows, f"/stats/frechet/{MPART}/partition_{i}")
        for r, mods in MODIFIED.items():
            assert o[r] == pytest.approx(np.mean([_occupancy(t, i) for t in mods]))
            assert f[r] == pytest.approx(np.mean([_frechet(t, i) for t in mods]))


def test_decision_log_one_readable_line_per_decision(run):
    rows = run["rows"]
    lines = [row["TextLog:text"][0] for row in rows[f"/log/{MPART}"]]
    decisions = [ln for ln in lines if " partition " in ln]
    assert len(decisions) == sum(len(m) for m in MODIFIED.values()) * N
    # one line spelled out in full
    assert (
        f"match {MATCH} round 1 demo 10 partition 0: o=0.05 (thr 0.3) f=4 (thr 6.5) -> "
        "accept_mid [modified] steps 0-9, beta=1"
    ) in decisions
    for r, mods in MODIFIED.items():
        for traj_id in mods:
            for i, (start, stop) in enumerate(BOUNDS):
                tag = "modified" if _truth_modified(r, traj_id, start, stop) else "clean"
                want = f"round {r} demo {traj_id} partition {i}: "
                (line,) = [ln for ln in decisions if want in ln]
                assert f"-> {_verdict(traj_id, i).value} [{tag}]" in line
    levels = {row["TextLog:level"][0] for row in rows[f"/log/{MPART}"]}
    assert levels == {"INFO", "WARN"}
    assert any("round 2: learner wins" in ln for ln in lines)
