"""``lfd-arena bench``: structure of the results (never the timings)."""

from __future__ import annotations

import argparse
import json
import math

import pytest

from harness import bench
from harness.bench.context import Context
from harness.bench.frechet import slope
from harness.bench.measure import machine_info
from harness.bench.render import plot_scaling
from harness.bench.run import run_bench
from harness.bench.sizes import EARLIER_DEFAULT
from harness.bench.tournament import _cpu_seconds_per_round, _small_tournament
from harness.cli import bench as bench_cli
from harness.tournament.config import TournamentConfig

ROW_FIELDS = (
    "id",
    "name",
    "status",
    "what",
    "measured",
    "baseline",
    "unit",
    "ratio",
    "target",
    "checks",
    "met",
    "timed",
    "details",
    "notes",
    "seconds",
    "loadavg",
)


def _tiny() -> bench.Sizes:
    return bench.Sizes.fast(
        sm_pairs=4,
        kernel_queries=8,
        kernel_refs=48,
        kernel_repeat=1,
        eval_trusted=3,
        eval_episodes=3,
        raw_steps=1500,
        step_repeat=1,
        gen_trajectories=4,
    )


@pytest.fixture(scope="module")
def cheap_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    doc = run_bench(["1", "policy-eval", "4"], fast=True, out=out, progress=False, sizes=_tiny())
    return out, doc


def test_cheap_rows_json_structure(cheap_run):
    out, doc = cheap_run
    on_disk = json.loads((out / "benchmarks.json").read_text())
    assert on_disk["rows"] == doc["rows"]
    assert on_disk["mode"] == "fast"
    for key in ("cpu_count", "cpu_model", "numba_threads"):
        assert key in on_disk["machine"]
    assert len(on_disk["loadavg_start"]) == 3 and len(on_disk["loadavg_end"]) == 3
    assert on_disk["date"] and on_disk["command"]
    assert [r["id"] for r in on_disk["rows"]] == ["1", "3", "4"]
    for row in on_disk["rows"]:
        for f in ROW_FIELDS:
            assert f in row, (row["id"], f)
        assert row["status"] == "ok", row["notes"]
        assert row["name"] == bench.ROWS[row["id"]]
        assert row["measured"] > 0 and row["baseline"] > 0
        assert math.isclose(row["ratio"], row["measured"] / row["baseline"], rel_tol=1e-9)
        assert row["met"] in (True, False)
        assert row["checks"] and all(c["met"] in (True, False) for c in row["checks"])
        assert row["met"] == all(c["met"] for c in row["checks"])
        assert row["target"] == " and ".join(
            f"{c['quantity']} {c['op']} {c['limit']:g}" for c in row["checks"]
        )
        assert len(row["loadavg"]) == 2
    frechet = on_disk["rows"][0]
    # the speed-up check is the ratio itself; ns/cell figures for 1 and all threads
    assert math.isclose(frechet["checks"][0]["value"], frechet["ratio"], rel_tol=1e-9)
    for key in ("ns_per_cell_1_thread", "ns_per_cell_all_threads", "speedup_all_threads"):
        assert frechet["details"][key] > 0
    # same pairs, same values
    assert frechet["details"]["max_rel_diff_vs_similaritymeasures"] < 1e-9


def test_cheap_rows_markdown(cheap_run):
    out, doc = cheap_run
    md = (out / "BENCHMARKS.md").read_text()
    assert "| # | what | measured | baseline | ratio | target | met? |" in md
    for row in doc["rows"]:
        assert f"\n| {row['id']} | {row['what']} |" in md
        assert f"### {row['id']}. " in md
    assert "AMD" in md or str(doc["machine"]["cpu_model"]) in md
    assert str(doc["machine"]["cpu_count"]) in md
    assert doc["command"] in md
    assert not (out / "learner_scaling.png").exists()  # scaling not requested
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temp files left


def test_refuses_to_overwrite(cheap_run):
    out, _ = cheap_run
    before = (out / "benchmarks.json").read_text()
    with pytest.raises(ValueError, match="--overwrite"):
        run_bench(["1"], fast=True, out=out, progress=False, sizes=_tiny())
    assert (out / "benchmarks.json").read_text() == before


def test_only_parsing():
    assert bench.parse_rows("1,frechet,scaling,3") == ["1", "3", "scaling"]
    assert bench.parse_rows(None) == list(bench.ROWS)
    assert bench.parse_rows(["memory", "sweep"]) == ["7", "8"]
    with pytest.raises(ValueError, match="unknown bench row"):
        bench.parse_rows("1,nope")


def test_register_adds_bench_subcommand(tmp_path):
    parser = argparse.ArgumentParser(prog="lfd-arena")
    sub = parser.add_subparsers(dest="command", required=True)
    bench_cli.register(sub)
    args = parser.parse_args(["bench", "--fast", "--out", str(tmp_path), "--only", "4,1"])
    assert args.fast and args.only == ["1", "4"] and args.out == str(tmp_path)
    assert not args.overwrite and not args.full_sweep
    assert callable(args.func)
    defaults = parser.parse_args(["bench"])
    assert defaults.out == "." and defaults.only is None and not defaults.fast
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "--only", "42"])


def test_fast_mode_skips_the_sweep_row_with_every_field(tmp_path):
    doc = run_bench(["8"], fast=True, out=None, progress=False)
    (row,) = doc["rows"]
    assert row["status"] == "skipped" and row["met"] is None
    for f in ROW_FIELDS:
        assert f in row


def test_row_and_check_semantics():
    row = bench.make_row(
        "6",
        what="w",
        measured=3.0,
        baseline=2.0,
        unit="s",
        measured_label="m",
        baseline_label="b",
        timed="t",
        checks=[bench.Check("ratio", 1.5, "<=", 1.1)],
    )
    assert row["ratio"] == 1.5 and row["met"] is False and row["target"] == "ratio <= 1.1"
    assert bench.Check("x", 2.0, ">=", 2.0).met is True
    assert bench.Check("x", None, ">=", 2.0).met is None
    # a row without a target is reported, never "met"
    free = bench.make_row(
        "10",
        what="w",
        measured=1.0,
        baseline=2.0,
        unit="rounds/min",
        measured_label="m",
        baseline_label="b",
        timed="t",
        checks=[],
    )
    assert free["met"] is None and free["ratio"] == 0.5 and free["target"] == "none (reported)"
    assert bench.parse_rows("10,9,2,scaling") == ["2", "9", "10", "scaling"]


def test_round_rows_play_the_earlier_default_tournament():
    """Rows 5 and 6 measure the earlier default tournament (the round-rate target's
    configuration) in the default sizes, the fast preset in fast mode; a round's cost is
    wall seconds x CPUs / rounds."""
    cfg = _small_tournament(Context(bench.Sizes.default(), print), record=False)
    for key, value in EARLIER_DEFAULT.items():
        assert getattr(cfg, key) == value, key
    assert (cfg.record, cfg.replay) == (False, False)
    assert cfg.n_pool >= cfg.rounds * cfg.n_demos  # no demonstration sent twice
    fast = _small_tournament(Context(bench.Sizes.fast(), print), record=True)
    assert fast.record and fast.n_demos == TournamentConfig.fast().n_demos
    assert _cpu_seconds_per_round({"wall_seconds": 30.0, "num_cpus": 2, "rounds": 75}) == 0.8


def test_scaling_plot_and_section():
    scaling = {
        "by_demos": {
            "trusted": 10,
            "partitions": 5,
            "expected": 1.0,
            "slope": 1.0,
            "points": [{"demos": n, "seconds": 0.01 * n} for n in (10, 20, 40)],
        },
        "by_length": {
            "demos": 5,
            "trusted": 5,
            "partitions": 1,
            "expected": 2.0,
            "slope": 2.0,
            "points": [{"length": L, "seconds": 1e-4 * L * L} for L in (25, 50, 100)],
        },
        "timed": "t",
        "loadavg": [0.1, 0.2],
    }
    png = plot_scaling(scaling)
    assert png.startswith(b"\x89PNG")
    assert slope([10, 20, 40], [0.1, 0.2, 0.4]) == pytest.approx(1.0)
    doc = {
        "command": "c",
        "date": "d",
        "mode": "fast",
        "wall_seconds": 1.0,
        "machine": machine_info(),
        "loadavg_start": [0, 0, 0],
        "loadavg_end": [0, 0, 0],
        "rows": [],
        "scaling": scaling,
    }
    md = bench.markdown(doc, with_plot=True)
    assert "![learner scaling](learner_scaling.png)" in md and "slope **2.00**" in md


def test_defended_fit_row_times_the_fit_beside_plain_bc():
    from harness.bench.sizes import Sizes

    doc = run_bench(["9"], fast=True, out=None, progress=False, sizes=Sizes.fast(fit_demos=12))
    (row,) = doc["rows"]
    assert row["status"] == "ok", row["notes"]
    assert row["ratio"] == pytest.approx(row["measured"] / row["baseline"])
    d = row["details"]
    assert 0 < d["scoring_seconds"] < row["measured"]
    assert d["partition_policies_stacked_seconds"] > 0 and d["partition_policies_loop_seconds"] > 0
    assert 0.0 <= d["accepted_fraction"] <= 1.0
    for f in ROW_FIELDS:
        assert f in row


def test_row_5_takes_the_best_run_of_each_cpu_count(monkeypatch):
    """Row 5 alternates 1- and 2-CPU runs and compares the fastest of each; row 6's
    record-off runs are row 5's 2-CPU runs, not new ones. Tournaments are scripted here:
    what is tested is which run each row reports."""
    import harness.bench.context as context_module
    from harness.bench.tournament import row_recording, row_tournament_cpus

    walls = {(1, False): [61.0, 58.0], (2, False): [33.0, 29.0], (2, True): [35.0, 31.0]}
    calls = []

    def fake_run(cfg, num_cpus, idle_seconds, memory):
        key = (num_cpus, cfg.record)
        wall = walls[key][sum(1 for c in calls if c == key)]
        calls.append(key)
        return {
            "wall_seconds": wall,
            "rounds_per_minute": 72 / wall * 60,
            "num_cpus": num_cpus,
            "rounds": 72,
            "matches": 18,
            "cores": list(range(num_cpus)),
            "loadavg": [0.0, 0.0],
            "mcap_bytes": 1,
            "recorded_messages": 1,
        }

    monkeypatch.setattr(context_module, "run_local_tournament", fake_run)
    ctx = Context(bench.Sizes.default(), lambda _msg: None)
    row5 = row_tournament_cpus(ctx)
    assert calls == [(1, False), (2, False), (1, False), (2, False)]
    assert row5["details"]["two_cpus"]["wall_seconds"] == 29.0
    assert row5["details"]["one_cpu"]["wall_seconds"] == 58.0
    assert math.isclose(row5["ratio"], 58.0 / 29.0)
    assert math.isclose(row5["details"]["cpu_seconds_per_round"]["two_cpus"], 29.0 * 2 / 72)
    row6 = row_recording(ctx)
    assert calls[4:] == [(2, True), (2, True)]
    assert (row6["measured"], row6["baseline"]) == (31.0, 29.0)
    assert any("run(s) 1, 2 are row 5's" in n for n in row6["notes"])
