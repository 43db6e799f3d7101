"""The README's Python quickstart runs as written and prints what its results hold."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _quickstart() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Python quickstart", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the Python quickstart holds one python block"
    return blocks[0]


def test_the_python_quickstart_runs_and_prints_its_results(tmp_path, monkeypatch, ray_session):
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_quickstart(), "README.md (Python quickstart)", "exec"), {})
    lines = out.getvalue().splitlines()
    (run,) = [p for p in (tmp_path / "runs").iterdir() if (p / "results.json").is_file()]
    results = json.loads((run / "results.json").read_text())
    best = results["leaderboard"][0]
    trusted = results["references"]["trusted_only"]["mean"]
    assert lines[0] == f"{best['learner']} {best['final_reward']['mean']} {trusted}"
    want = [
        f"{m['match']} {r['round']} {r['winner']} {r['n_modified_accepted']}"
        for m in results["matches"]
        for r in m["rounds"]
    ]
    assert sorted(lines[1 : 1 + len(want)]) == sorted(want), "one line per recorded round"
    sweep = json.loads((tmp_path / "runs" / "sweep" / "sweep.json").read_text())
    rows = [ln.split() for ln in lines[1 + len(want) :]]
    assert len(rows) == len(sweep["over_seeds"]) > 0, "one line per learner, attack and sigma"
    for row, want in zip(rows, sweep["over_seeds"], strict=True):
        assert row[:3] == [want["attack"], str(want["sigma"]), want["learner"]]
        assert float(row[3]) == pytest.approx(want["mean"])
