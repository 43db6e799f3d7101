"""The run directories of harness.outputs: a run that wrote nothing removes the directories
it created and nothing else; runs without an id started in the same second get distinct
directories; a directory that holds a run is refused."""

from __future__ import annotations

import pytest

from harness.outputs import LOCK, claim_run_dir, discard_run_dir, first_missing


def test_a_run_that_wrote_nothing_leaves_no_directory_it_created(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    created = first_missing(out.absolute())
    assert created == (tmp_path / "a").absolute()
    out.mkdir(parents=True)
    (out / "tournament.mcap").write_bytes(b"")
    (out / LOCK).write_bytes(b"")
    discard_run_dir(out, created, ("tournament.mcap",))
    assert not (tmp_path / "a").exists() and tmp_path.exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "other").write_text("x")
    discard_run_dir(kept, None, ("tournament.mcap",))
    assert (kept / "other").exists()


def test_runs_started_in_the_same_second_claim_distinct_directories(tmp_path, monkeypatch):
    import harness.outputs

    monkeypatch.setattr(harness.outputs.time, "strftime", lambda fmt: "20250101-000000")
    first, created = claim_run_dir(tmp_path / "runs", "", marker="results.json", overwrite=False)
    second, again = claim_run_dir(tmp_path / "runs", "", marker="results.json", overwrite=False)
    assert (first.name, second.name) == ("20250101-000000", "20250101-000000-2")
    assert created == (tmp_path / "runs").absolute() and again == second.absolute()


def test_a_directory_holding_a_run_is_refused_unless_overwritten(tmp_path):
    out, created = claim_run_dir(tmp_path, "run", marker="results.json", overwrite=False)
    assert created == out.absolute()
    (out / "results.json").write_text("{}")
    with pytest.raises(ValueError, match="already holds a run"):
        claim_run_dir(tmp_path, "run", marker="results.json", overwrite=False)
    again, created = claim_run_dir(tmp_path, "run", marker="results.json", overwrite=True)
    assert again == out and created is None
