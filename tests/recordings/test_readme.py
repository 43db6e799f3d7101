"""The README documents every field of every message, and its reading example runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from recordings.schema import _MESSAGES, TOPIC_TYPES

README = Path(__file__).resolve().parents[2] / "recordings" / "README.md"


def test_every_field_is_documented():
    text = README.read_text()
    for msg, fields in _MESSAGES.items():
        section = text.split(f"### `lfd_arena.{msg}`", 1)
        assert len(section) == 2, f"no section for {msg}"
        body = section[1].split("\n### ", 1)[0]
        for number, (name, type_name, repeated) in enumerate(fields, start=1):
            kind = f"repeated {type_name}" if repeated else type_name
            assert f"| {number} | `{name}` | {kind} |" in body, (msg, name)
        rows = re.findall(r"^\| (\d+) \| `", body, flags=re.M)
        assert len(rows) == len(fields), f"{msg}: README lists fields that do not exist"
    for topic, msg in TOPIC_TYPES.items():
        assert f"| `{topic}` | `lfd_arena.{msg}`" in text


def test_readme_example_runs(sample_run, tmp_path):
    run = sample_run("run.mcap")
    code = README.read_text().split("## Reading a run with only", 1)[1].split("```python\n", 1)[1]
    code = code.split("```", 1)[0]
    assert len(code.strip().splitlines()) <= 12
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=run.path.parent,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert len(out.stdout.splitlines()) == len(run.on("/demos"))
