"""A tournament's results.json read into its records and written back: the committed runs
round-trip value for value, and a file of another (or no) schema version, or one lacking
a field, is a one-line error naming it (exit 2 from the command that reads it)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from harness.cli import main
from harness.reproduce.tables import TABLES
from harness.tournament.records import (
    SCHEMA_VERSION,
    MissingResultsField,
    ResultsError,
    TournamentResults,
    load_results,
)

REPO = Path(__file__).resolve().parents[2]
COMMITTED = sorted((REPO / "results").glob("*/results.json"))


@pytest.mark.parametrize("path", COMMITTED, ids=[p.parent.name for p in COMMITTED])
def test_a_committed_run_round_trips_value_for_value(path):
    text = path.read_text()
    res = load_results(path)
    assert res.run is not None and res.matches and res.leaderboard
    # the same JSON text: every value, its type and the key order
    assert json.dumps(res.to_json(), indent=2, default=float) == text
    assert json.loads(text)["schema_version"] == SCHEMA_VERSION


def _committed(tmp_path: Path, change) -> Path:
    doc = json.loads((REPO / "results" / "figure3" / "results.json").read_text())
    change(doc)
    path = tmp_path / "results.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.pop("schema_version"), "results of schema version none; this lfd-arena "),
        (lambda d: d.update(schema_version=2), "results of schema version 2; this lfd-arena"),
        (lambda d: d.update(schema_version="1"), 'results of schema version "1"'),
        (lambda d: d.pop("nash"), "results without the field 'nash'"),
        (lambda d: d["matches"][0].pop("rounds"), "results without the field 'rounds'"),
        (lambda d: d.update(leaderboard=7), "malformed results"),
    ],
)
def test_a_file_this_version_cannot_read_is_one_line_naming_it(tmp_path, change, message):
    path = _committed(tmp_path, change)
    with pytest.raises(ResultsError) as err:
        load_results(path)
    text = str(err.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text


def test_a_missing_field_is_also_a_lookup_error():
    doc = json.loads((REPO / "results" / "figure3" / "results.json").read_text())
    doc.pop("leaderboard")
    with pytest.raises(KeyError) as err:
        TournamentResults.from_json(doc, source="x/results.json")
    assert isinstance(err.value, MissingResultsField) and isinstance(err.value, ValueError)
    assert str(err.value).startswith("x/results.json: results without the field 'leaderboard'")


def test_not_json_or_missing_is_one_line(tmp_path):
    with pytest.raises(ResultsError, match="no such file"):
        load_results(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text("[1, 2]")
    with pytest.raises(ResultsError, match="not a JSON object"):
        load_results(tmp_path / "bad.json")


def test_regenerate_readme_refuses_an_unversioned_results_file(tmp_path, capsys):
    root = tmp_path / "repo"
    root.mkdir()
    for name in ("README.md", "pyproject.toml"):
        shutil.copy2(REPO / name, root / name)
    if (REPO / "docs").is_dir():  # the pages the tables are rendered into
        shutil.copytree(REPO / "docs", root / "docs")
    for rel in {rel for t in TABLES.values() for rel in t.sources}:
        (root / "results" / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / "results" / rel, root / "results" / rel)
    path = root / "results" / "tournament" / "results.json"
    doc = json.loads(path.read_text())
    doc.pop("schema_version")
    path.write_text(json.dumps(doc, indent=2))
    before = (root / "README.md").read_bytes()
    assert main(["regenerate", "--readme", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd-arena: error: ")
    assert f"{path}: results of schema version none; this lfd-arena reads version 1" in err[0]
    assert (root / "README.md").read_bytes() == before
