"""``recordings.replay`` at the size of a default tournament: a recording with its message
counts (its 90 strategy matches x 8 rounds, 48 demonstrations of 5 partitions per round,
20 evaluation episodes per round, the pool) is built from synthetic records with ``RecordingWriter``,
replayed, and the ``.rrd`` is checked with the real ``rerun`` command: ``rerun rrd verify``
accepts it, ``rerun rrd stats`` reads its chunk index, and the chunk count and the size stay
within bounds. A per-partition ``log`` wrote 43,423 chunks for a run of 72 rounds (about
600 a round), which ``verify`` rejected; the bulk replay writes a chunk per round entity (6
a round: a match's demonstrations, partitions, verdicts, modified steps, evaluation paths
and landers) and one or two per time series and log of a match.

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
from tests.recordings.factories import write_tournament_sized_run

ROUND_ENTITIES = 6  # the entities logged each round (see the module's docstring)
MATCH_SERIES = 16  # a match's time series and its decision log
MAX_SIZE_RATIO = 2.0  # .rrd bytes / .mcap bytes
MATCHES = 3 * 3 * 10  # the default tournament: 3 expert x 3 learner strategies x 10 seeds
ROUNDS = 8
MAX_CHUNKS = MATCHES * (ROUND_ENTITIES * ROUNDS + 2 * MATCH_SERIES) * 3 // 2
"""Half as many again as the bulk writer's design gives: 10,800 for the default, where a
per-partition ``log`` would write about 600 a round (430,000)."""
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
    rrd = replay.replay_to_rrd(mcap, progress=False)
    return {"mcap": mcap, "rrd": rrd, "counts": counts}


def test_the_recording_has_the_size_of_a_default_tournament(big):
    counts = big["counts"]
    for topic, n in TOURNAMENT_COUNTS.items():
        assert counts[topic] == n, topic
    n = TOURNAMENT_COUNTS["/demos"]
    assert 0.35 * n < counts["/modifications"] < 0.6 * n


def test_rerun_rrd_verify_accepts_it(big):
    out = _rerun("rrd", "verify", str(big["rrd"]))
    assert out.returncode == 0, (out.stdout + out.stderr)[-2000:]
    assert "verified without error" in out.stdout + out.stderr


def test_rerun_rrd_stats_reads_the_chunk_index_and_counts_few_chunks(big):
    out = _rerun("rrd", "stats", str(big["rrd"]))
    assert out.returncode == 0, out.stderr[-2000:]
    # it exits 0 even when the chunk index cannot be read, and logs an ERROR instead
    assert "ERROR" not in out.stderr, out.stderr[-2000:]
    assert "failed to parse chunk index" not in out.stderr
    found = re.search(r"^num_chunks = (\d.*)$", out.stdout, flags=re.M)
    assert found, out.stdout[:2000]
    n_stats = int(re.sub(r"\D", "", found.group(1)))  # digits grouped by a (thin) space
    # stats counts the blueprint's chunks too; RrdReader streams the recording's only
    n_read = sum(1 for _ in RrdReader(big["rrd"]).stream())
    assert 0 < n_read <= n_stats
    assert n_stats <= MAX_CHUNKS, f"{n_stats} chunks"


def test_the_rrd_is_at_most_twice_the_mcap(big):
    rrd, mcap = big["rrd"].stat().st_size, big["mcap"].stat().st_size
    assert rrd <= MAX_SIZE_RATIO * mcap, f".rrd {rrd / 1e6:.1f} MB, .mcap {mcap / 1e6:.1f} MB"


def test_everything_is_drawn(big):
    strips = markers = landers = paths = 0
    entities = set()
    for chunk in RrdReader(big["rrd"]).stream():
        entities.add(chunk.entity_path)
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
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
    assert sum(p.startswith("/log/") for p in entities) == n_matches
    assert sum(p.endswith("/sigma_adv") for p in entities) == n_matches
