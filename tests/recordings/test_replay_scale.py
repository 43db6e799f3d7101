"""``recordings.replay`` at the size of a default tournament: a recording with its message
counts (its 90 strategy matches x 8 rounds, 48 demonstrations of 5 partitions per round,
20 evaluation episodes per round, the pool) is built from synthetic records with ``RecordingWriter``,
replayed twice, by default (every match's series, one match's paths) and with every match's
paths (``all_matches``, ``--all``), and each ``.rrd`` is checked with the real ``rerun``
command: ``rerun rrd verify`` accepts it, ``rerun rrd stats`` reads its chunk index, and the
chunk count and the size stay within bounds. A per-partition ``log`` wrote 43,423 chunks for
a run of 72 rounds (about 600 a round), which ``verify`` rejected; the bulk replay writes a
chunk per round entity (6 a round: a match's demonstrations, partitions, verdicts, modified
steps, evaluation paths and landers), as many clears (a round's entities are cleared at the
next round) and one or two per time series and log of a drawn match, and a few for the
series of every match (one entity per series, an instance per match).

Not marked slow: building and replaying take one to two minutes on 2 cores.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rerun")
from rerun.chunk import RrdReader

from recordings import replay
from recordings.convert import rewrite
from tests.recordings.factories import write_tournament_sized_run

ROUND_ENTITIES = 6  # the entities logged each round (see the module's docstring)
MATCH_SERIES = 16  # a match's time series and its decision log
MAX_SIZE_RATIO = 2.0  # .rrd bytes / bytes of the recording written whole
MATCHES = 3 * 3 * 10  # the default tournament: 3 expert x 3 learner strategies x 10 seeds
ROUNDS = 8
MATCH_CHUNKS = 2 * ROUND_ENTITIES * ROUNDS + 2 * MATCH_SERIES
"""A drawn match's chunks by the bulk writer's design: its round entities, their clears, its
series (styling and values) and its log."""
EVERY_MATCH_CHUNKS = 2 * MATCH_SERIES + 50
"""The series of every match and their log, and the blueprint's few dozen chunks."""
MAX_CHUNKS = (MATCHES * MATCH_CHUNKS + EVERY_MATCH_CHUNKS) * 3 // 2
"""Half as many again as the bulk writer's design gives for ``--all``: about 20,000 for the
default tournament, where a per-partition ``log`` would write about 600 a round (430,000)."""
MAX_DEFAULT_CHUNKS = (MATCH_CHUNKS + EVERY_MATCH_CHUNKS) * 3 // 2
"""The same for the default replay, one match's paths."""
TOURNAMENT_COUNTS = {
    "/matches": 2 * MATCHES,  # a start and an end event
    "/pool/clean": 325 * MATCHES,
    "/demos": 48 * ROUNDS * MATCHES,  # 40 demonstrations and 8 DAgger rollouts a round
    "/decisions": 5 * 48 * ROUNDS * MATCHES,  # 5 partitions each
    "/eval/episodes": 20 * ROUNDS * MATCHES,
    "/rounds": ROUNDS * MATCHES,
}


def _rerun_exe() -> str:
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        pytest.skip("no rerun CLI (it comes with rerun-sdk)")
    return exe


def _rerun(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [_rerun_exe(), *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, RERUN_ANALYTICS="false"),
    )


@pytest.fixture(scope="module")
def big(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("replay_scale")
    mcap = root / "tournament.mcap"
    counts = write_tournament_sized_run(mcap)
    everything = replay.write_replay(mcap, root / "all.rrd", all_matches=True, progress=False)
    default = replay.write_replay(mcap, progress=False)
    return {
        "mcap": mcap,
        "rrd": everything.path,
        "default": default,
        "all": everything,
        "counts": counts,
    }


def _num_chunks(rrd: Path) -> int:
    out = _rerun("rrd", "stats", str(rrd))
    assert out.returncode == 0, out.stderr[-2000:]
    # it exits 0 even when the chunk index cannot be read, and logs an ERROR instead
    assert "ERROR" not in out.stderr, out.stderr[-2000:]
    assert "failed to parse chunk index" not in out.stderr
    found = re.search(r"^num_chunks = (\d.*)$", out.stdout, flags=re.M)
    assert found, out.stdout[:2000]
    n_stats = int(re.sub(r"\D", "", found.group(1)))  # digits grouped by a (thin) space
    # stats counts the blueprint's chunks too; RrdReader streams the recording's only
    n_read = sum(1 for _ in RrdReader(rrd).stream())
    assert 0 < n_read <= n_stats
    return n_stats


def test_the_recording_has_the_size_of_a_default_tournament(big):
    counts = big["counts"]
    for topic, n in TOURNAMENT_COUNTS.items():
        assert counts[topic] == n, topic
    n = TOURNAMENT_COUNTS["/demos"]
    assert 0.35 * n < counts["/modifications"] < 0.6 * n


@pytest.mark.parametrize("which", ["default", "all"])
def test_rerun_rrd_verify_accepts_it(big, which):
    out = _rerun("rrd", "verify", str(big[which].path))
    assert out.returncode == 0, (out.stdout + out.stderr)[-2000:]
    assert "verified without error" in out.stdout + out.stderr


def test_rerun_rrd_stats_reads_the_chunk_index_and_counts_few_chunks(big):
    n_all = _num_chunks(big["rrd"])
    assert n_all <= MAX_CHUNKS, f"{n_all} chunks"
    n_default = _num_chunks(big["default"].path)
    assert n_default <= MAX_DEFAULT_CHUNKS, f"{n_default} chunks"


def test_the_rrd_is_at_most_twice_the_recording_written_whole(big, tmp_path):
    # the records' own size: every trajectory whole, every array raw (format version 1's
    # layout); version 2 writes the repeated pools and the demonstrations as references
    whole = rewrite(big["mcap"], tmp_path / "whole.mcap", compact=False).bytes_out
    rrd = big["rrd"].stat().st_size
    assert rrd <= MAX_SIZE_RATIO * whole, f".rrd {rrd / 1e6:.1f} MB, whole {whole / 1e6:.1f} MB"
    assert big["mcap"].stat().st_size < whole / 4  # 8 of a seed's 9 matches copy its pool


def test_the_default_replay_draws_one_match_and_every_match_s_series(big):
    default, everything = big["default"], big["all"]
    n_matches = TOURNAMENT_COUNTS["/matches"] // 2
    assert len(default.matches) == n_matches and len(default.shown) == 1
    assert sorted(everything.shown) == sorted(default.matches)
    (shown,) = default.shown
    drawn, series = set(), {}
    for chunk in RrdReader(default.path).stream():
        path = chunk.entity_path
        if path.startswith("/match/") and path.count("/") > 2:
            drawn.add(path.split("/")[2])
        if path.startswith("/stats/every_match/") and not chunk.is_static:
            batch = chunk.to_record_batch()
            series[path] = {len(v) for v in batch.column("Scalars:scalars").to_pylist()}
    assert drawn == {shown}  # the paths of one match (its id is a safe entity part)
    assert series["/stats/every_match/game/sigma_adv"] == {n_matches}  # a line per match
    assert series["/stats/every_match/reward/mean_reward"] == {n_matches}
    # a tenth of --all's size at most: one match's paths of 90 (a bound by design)
    assert default.path.stat().st_size <= everything.path.stat().st_size / 10


def test_everything_is_drawn(big):
    strips = markers = landers = paths = 0
    entities = set()
    for chunk in RrdReader(big["rrd"]).stream():
        entities.add(chunk.entity_path)
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if "Clear:is_recursive" in batch.schema.names:
            continue  # a round's entities cleared at the next round
        path = chunk.entity_path
        if path.endswith("/partitions"):
            strips += sum(len(s) for s in batch.column("LineStrips2D:strips").to_pylist())
        elif path.endswith("/verdicts"):
            markers += sum(len(p) for p in batch.column("Points2D:positions").to_pylist())
        elif path.endswith("/lander"):
            landers += 1
        elif path.endswith("/eval/" + path.split("/eval/")[-1].split("/")[0] + "/paths"):
            paths += sum(len(s) for s in batch.column("LineStrips2D:strips").to_pylist())
    assert strips == markers == TOURNAMENT_COUNTS["/decisions"]
    assert paths == TOURNAMENT_COUNTS["/eval/episodes"]
    assert landers == TOURNAMENT_COUNTS["/rounds"]  # one learner per match
    n_matches = TOURNAMENT_COUNTS["/matches"] // 2  # a start and an end event each
    per_match = {p for p in entities if "/every_match" not in p}
    assert sum(p.startswith("/log/") for p in per_match) == n_matches
    assert sum(p.endswith("/sigma_adv") for p in per_match) == n_matches
    assert {"/log/every_match", "/stats/every_match/game/sigma_adv"} <= entities
