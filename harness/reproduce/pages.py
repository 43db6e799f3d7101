"""The generated tables' markers in README.md and the documentation pages: checked, and the
lines between them re-rendered from ``results/`` (``lfd-arena regenerate --readme``)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from harness.reproduce.tables import TABLES, Docs, read_text, render
from recordings import write_atomic

__all__ = ["check_markers", "render_readme", "update_readme"]

_OPEN = re.compile(r"^(?P<indent>[ \t]*)<!-- generated: (?P<name>\S+) -->[ \t]*$")
_CLOSE = re.compile(r"^[ \t]*<!-- /generated -->[ \t]*$")
_ANY = re.compile(r"^[ \t]*<!--\s*/?\s*generated\b")


class _Block(NamedTuple):
    name: str
    indent: str
    start: int
    """Index of the opening marker's line."""
    end: int
    """Index of the closing marker's line."""


def _blocks(lines: Sequence[str], where: str) -> list[_Block]:
    """The marker pairs of ``lines`` (an unknown name, an unclosed, nested, stray or
    malformed marker: a ValueError naming it and its line)."""
    blocks: list[_Block] = []
    opened: tuple[int, str, str] | None = None
    for i, line in enumerate(lines):
        body = line.rstrip("\r\n")
        m = _OPEN.match(body)
        if m:
            if opened is not None:
                raise ValueError(
                    f"{where}: marker {opened[1]!r} (line {opened[0] + 1}) is not closed "
                    f"(<!-- /generated -->) before marker {m['name']!r} (line {i + 1})"
                )
            if m["name"] not in TABLES:
                raise ValueError(
                    f"{where}: unknown marker {m['name']!r} (line {i + 1}); known: {', '.join(TABLES)}"
                )
            opened = (i, m["name"], m["indent"])
        elif _CLOSE.match(body):
            if opened is None:
                raise ValueError(f"{where}: line {i + 1}: <!-- /generated --> closes no marker")
            blocks.append(_Block(opened[1], opened[2], opened[0], i))
            opened = None
        elif _ANY.match(body):
            raise ValueError(f"{where}: line {i + 1}: malformed marker {body.strip()!r}")
    if opened is not None:
        raise ValueError(
            f"{where}: marker {opened[1]!r} (line {opened[0] + 1}) is never closed "
            "(no <!-- /generated --> after it)"
        )
    if not blocks:
        raise ValueError(
            f"{where}: no generated tables (markers <!-- generated: NAME --> ... <!-- /generated -->)"
        )
    return blocks


def check_markers(text: str, where: str = "README.md") -> list[str]:
    """The marker names of ``text``, in order; bad markers (or none): a ValueError."""
    return [b.name for b in _blocks(text.splitlines(keepends=True), where)]


def render_readme(text: str, docs: Path | Docs, where: str = "README.md") -> str:
    """``text`` with the lines between every marker pair replaced by its table rendered from
    ``docs`` (indented as its opening marker, with that line's line ending). Everything
    outside the markers is kept as it is."""
    d = docs if isinstance(docs, Docs) else Docs(Path(docs))
    lines = text.splitlines(keepends=True)
    out: list[str] = []
    done = 0
    for b in _blocks(lines, where):
        marker = lines[b.start]
        eol = marker[len(marker.rstrip("\r\n")) :]  # a closing marker follows: never empty
        out += lines[done : b.start + 1]
        out += [f"{b.indent}{row}{eol}" for row in render(b.name, d).split("\n")]
        done = b.end
    out += lines[done:]
    return "".join(out)


def update_readme(root: Path) -> tuple[list[str], bool]:
    """Re-render the generated tables of ``root/README.md`` from ``root/results`` and write it
    back atomically if anything changed. Returns the tables' names and whether it changed;
    nothing is written on any error."""
    path = Path(root) / "README.md"
    text = read_text(path, "its tables are rendered from results/")
    new = render_readme(text, Path(root) / "results", where=str(path))
    names = check_markers(new, where=str(path))
    if new != text:
        write_atomic(path, new.encode("utf-8"))
    return names, new != text
