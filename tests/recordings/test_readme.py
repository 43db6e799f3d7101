"""The README documents every field of every message, and its reading example runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

from recordings import open_recording
from recordings.schema import _MESSAGES, TOPIC_TYPES, message_class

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
    assert len(code.strip().splitlines()) <= 35  # a page's example: references, delta arrays
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=run.path.parent,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == len(run.on("/demos"))
    with open_recording(run.path) as rec:
        entries = list(rec.entries("/demos"))
    assert any(r.ref for r in _raw_demos(run.path)), "the sample has no references to resolve"
    for line, e in zip(lines, entries, strict=True):  # what the reader resolves, printed alike
        d = e.record
        assert line.startswith(f"{e.match} {e.round} {d.id} {d.obs.shape} {d.acts[:5]} ")


def _raw_demos(path):
    cls = message_class("Trajectory")
    with open(path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/demos"]):
            yield cls.FromString(message.data)
