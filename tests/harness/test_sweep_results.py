"""sweep.json as records (harness.sweep.results): every committed sweep reads back and writes
its own text again; a file without the schema version, of another version or lacking a field
is a one-line error naming it, and exit 2 where the command line reads it."""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from harness.cli import main
from harness.reproduce.pages import page_paths
from harness.reproduce.tables import TABLES
from harness.sweep.results import SCHEMA_VERSION, SweepResults, load_sweep

REPO = Path(__file__).resolve().parents[2]
COMMITTED = sorted((REPO / "results").glob("sweep*/sweep.json"))
HEADLINE = REPO / "results" / "sweep-headline" / "sweep.json"


def test_every_committed_sweep_reads_back_and_writes_its_own_text():
    assert len(COMMITTED) >= 10
    for path in COMMITTED:
        text = path.read_text(encoding="utf-8")
        assert json.loads(text)["schema_version"] == SCHEMA_VERSION
        assert json.dumps(load_sweep(path).to_json(), indent=2) == text, path


def test_an_older_sweep_keeps_what_it_did_not_have():
    """A sweep written before the worst cases and the later configuration fields reads with
    their defaults and is written back without them."""
    res = load_sweep(REPO / "results" / "sweep-earlier-seeds" / "sweep.json")
    assert res.worst_case is None and res.worst_paired is None
    assert res.config.every_attack is False and res.config.max_memory_mb == 0
    doc = res.to_json()
    assert "worst_case" not in doc and "every_attack" not in doc["config"]
    older = [p for p in res.points if p.detection is not None]
    assert older and all(p.detection.modified_demos is None for p in older)
    assert "modified_demos" not in doc["points"][res.points.index(older[0])]["detection"]


def _drop(*keys: Any) -> Callable[[dict[str, Any]], None]:
    """Removes the field at the path ``keys`` of a document."""

    def apply(doc: dict[str, Any]) -> None:
        at: Any = doc
        for k in keys[:-1]:
            at = at[k]
        del at[keys[-1]]

    return apply


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_drop("schema_version"), "no schema_version"),
        (lambda d: d.update(schema_version=2), "sweep.json schema 2;"),
        (lambda d: d.update(schema_version="1"), "sweep.json schema '1';"),
        (_drop("over_seeds"), "missing field(s) over_seeds"),
        (_drop("config", "seeds"), "config: missing field(s) seeds"),
        (_drop("points", 3, "mean"), "points[3]: missing field(s) mean"),
        (_drop("detection", 0, "tp"), "detection[0]: missing field(s) tp"),
        (lambda d: d.update(extra=1), "unknown field(s) extra"),
        (lambda d: d.update(points={}), "points: not a JSON array"),
    ],
)
def test_a_bad_sweep_json_is_a_one_line_error_naming_it(tmp_path, change, message):
    doc = json.loads(HEADLINE.read_text())
    change(doc)
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError) as info:
        load_sweep(path)
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"{path}: ") and message in text, text


def test_an_unreadable_sweep_json_is_a_one_line_error_naming_it(tmp_path):
    path = tmp_path / "sweep.json"
    path.write_text("{")
    with pytest.raises(ValueError, match=f"^{re.escape(str(path))}: not valid JSON"):
        load_sweep(path)
    with pytest.raises(ValueError, match=re.escape("nothing.json: cannot read")):
        load_sweep(tmp_path / "nothing.json")


def test_a_sweep_json_of_records_is_its_document():
    """What a sweep returns is what it writes: the records to JSON and back are the same."""
    res = SweepResults.from_json(json.loads(HEADLINE.read_text()), HEADLINE)
    again = SweepResults.from_json(res.to_json())
    assert json.dumps(again.to_json()) == json.dumps(res.to_json())
    assert again.points[0].ci95 == res.points[0].ci95 and isinstance(res.points[0].ci95, tuple)


def _project(tmp_path: Path) -> Path:
    """A copy of the repository's pages, pyproject.toml and every results file a table
    reads."""
    root = tmp_path / "repo"
    root.mkdir()
    shutil.copy2(REPO / "pyproject.toml", root / "pyproject.toml")
    for page in page_paths(REPO):
        rel = page.relative_to(REPO)
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(page, root / rel)
    for rel in {rel for t in TABLES.values() for rel in t.sources}:
        (root / "results" / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / "results" / rel, root / "results" / rel)
    return root


def test_the_command_line_refuses_a_sweep_json_without_its_schema_version(tmp_path, capsys):
    root = _project(tmp_path)
    path = root / "results" / "sweep-headline" / "sweep.json"
    doc = json.loads(path.read_text())
    del doc["schema_version"]
    path.write_text(json.dumps(doc, indent=2))
    assert main(["regenerate", "--readme", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd-arena: error: "), err
    assert f"{path}: no schema_version" in err[0]
