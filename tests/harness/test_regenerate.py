"""lfd-arena regenerate: a run replaces its results/NAME only once it has finished."""

import json

import pytest

from harness.cli import main
from harness.reproduce.regenerate import RUNS, Run, regenerate, select


def test_every_run_is_listed_with_its_command(capsys):
    assert main(["regenerate", "--list"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == len(RUNS)
    assert "--seeds " + ",".join(map(str, range(80, 100))) in out and "--locality partition" in out
    with pytest.raises(ValueError, match="unknown run"):
        select(["nope"])


def test_a_run_replaces_its_outputs_only_when_it_succeeds(tmp_path):
    (tmp_path / "pyproject.toml").write_text("")
    ok = Run("quick", ("sweep", "--fast"), "a quick sweep", 1)
    regenerate([ok], tmp_path, say=lambda _: None)
    docs = tmp_path / "results" / "quick"
    names = sorted(p.name for p in docs.iterdir())
    assert {"report.md", "sweep.json", "reward_vs_sigma.png"} <= set(names)
    assert not any(n.endswith(".mcap") for n in names)
    # the run's output directory is recorded as where it now lives, not the temporary one
    assert json.loads((docs / "sweep.json").read_text())["config"]["out"] == "results/quick"
    before = {p.name: p.read_bytes() for p in docs.iterdir()}

    bad = Run("quick", ("sweep", "--fast", "--sigmas", "2"), "fails at once", 1)
    with pytest.raises(RuntimeError, match="results/quick is unchanged"):
        regenerate([bad], tmp_path, say=lambda _: None)
    assert {p.name: p.read_bytes() for p in docs.iterdir()} == before
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["quick"]


def test_a_failed_run_ends_the_command_with_one_line(tmp_path, capsys, monkeypatch):
    import harness.reproduce.regenerate as regen

    (tmp_path / "pyproject.toml").write_text("")
    bad = Run("sweep", ("sweep", "--fast", "--sigmas", "2"), "fails at once", 1)
    monkeypatch.setattr(regen, "RUNS", (bad,))
    assert main(["regenerate", "--root", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lfd-arena: error: sweep failed") and "unchanged" in err[-1]
    assert not (tmp_path / "results").exists() or not any((tmp_path / "results").iterdir())


def test_the_benchmark_names_its_output_as_installed_not_the_temporary_one(tmp_path):
    """The benchmark's files carry the command that wrote them; installed at the root, they
    must say ``--out .`` and never the temporary directory of the run."""
    (tmp_path / "pyproject.toml").write_text("")
    run = Run("bench", ("bench", "--fast", "--only", "4"), "one cheap row", 1)
    regenerate([run], tmp_path, say=lambda _: None)
    md = (tmp_path / "BENCHMARKS.md").read_text()
    doc = json.loads((tmp_path / "benchmarks.json").read_text())
    assert "--out ." in doc["command"] and "--out ." in md
    assert "lfd-regen-" not in md and "lfd-regen-" not in doc["command"]
    assert [r["id"] for r in doc["rows"]] == ["4"]


def test_each_committed_tournament_is_reproduced_by_its_command():
    """A run's command parses to the configuration its committed results.json records
    (where it runs aside): changing a default must not change what an older run's command
    computes."""
    from pathlib import Path

    from harness.cli import build_parser
    from harness.cli.tournament import config_from_args
    from harness.tournament.config import TournamentConfig

    runtime = {"out", "run_id", "address", "num_cpus", "max_active", "replay"}
    checked = 0
    for run in RUNS:
        path = Path(__file__).parents[2] / "results" / run.name / "results.json"
        if run.command != "tournament" or not path.is_file():
            continue
        committed = TournamentConfig.from_dict(json.loads(path.read_text())["config"]).to_dict()
        parsed = config_from_args(build_parser().parse_args(list(run.argv))).to_dict()
        assert {k: v for k, v in parsed.items() if k not in runtime} == {
            k: v for k, v in committed.items() if k not in runtime
        }, run.name
        checked += 1
    assert checked >= 6


def test_each_committed_sweep_is_reproduced_by_its_command():
    """The same for the sweeps: a committed sweep.json's configuration (a key an older
    version did not write taking the value it played) is what its command parses to."""
    from pathlib import Path

    from harness.cli import build_parser
    from harness.cli.sweep import sweep_config_from_args
    from harness.sweep.config import config_of_recording

    runtime = {"out", "overwrite", "record", "address", "workers"}
    checked = 0
    for run in RUNS:
        path = Path(__file__).parents[2] / "results" / run.name / "sweep.json"
        if run.command != "sweep" or not path.is_file():
            continue
        config = json.loads(path.read_text())["config"]
        committed = config_of_recording(config, Path("x"), {}).__dict__
        parsed = sweep_config_from_args(build_parser().parse_args(list(run.argv))).__dict__
        assert {k: v for k, v in parsed.items() if k not in runtime} == {
            k: v for k, v in committed.items() if k not in runtime
        }, run.name
        checked += 1
    assert checked >= 7
