"""The generated tables' markers in README.md and the documentation pages: checked, and the
lines between them re-rendered from ``results/`` (``lfd-arena regenerate --readme``)."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from harness.reproduce.tables import TABLES, Docs, read_text, render
from recordings import write_atomic

__all__ = [
    "PagesUpdate",
    "check_markers",
    "page_paths",
    "page_tables",
    "render_page",
    "update_pages",
]

_OPEN = re.compile(r"^(?P<indent>[ \t]*)<!-- generated: (?P<name>\S+) -->[ \t]*$")
_CLOSE = re.compile(r"^[ \t]*<!-- /generated -->[ \t]*$")
_ANY = re.compile(r"^[ \t]*<!--\s*/?\s*generated\b")

README = "README.md"
"""The landing page, relative to the repository's root: it may repeat a table of ``docs/``."""
DOCS = "docs"
"""The documentation pages' directory: every ``*.md`` under it, at any depth, is a page."""
_WHY = "its tables are rendered from results/"


class _Block(NamedTuple):
    name: str
    indent: str
    start: int
    """Index of the opening marker's line."""
    end: int
    """Index of the closing marker's line."""


@dataclasses.dataclass(frozen=True)
class PagesUpdate:
    """What :func:`update_pages` found and wrote; paths relative to the repository's root."""

    tables: tuple[str, ...]
    """Every generated table's name, once each, in the order of the pages."""
    pages: tuple[Path, ...]
    """The pages that hold generated tables."""
    changed: tuple[Path, ...]
    """The pages rewritten (none when every table already was what ``results/`` gives)."""

    def summary(self) -> str:
        """One line: how many tables in how many pages, and which pages were rewritten."""
        head = f"{len(self.tables)} generated table(s) in {len(self.pages)} page(s)"
        if not self.changed:
            return f"{head} unchanged: already as results/ gives them"
        return f"{head}: rewritten {', '.join(p.as_posix() for p in self.changed)}"


def _blocks(lines: Sequence[str], where: str) -> list[_Block]:
    """The marker pairs of ``lines``, possibly none (an unknown name, an unclosed, nested,
    stray or malformed marker: a ValueError naming it and its line)."""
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
    return blocks


def _no_tables(where: str) -> ValueError:
    return ValueError(
        f"{where}: no generated tables (markers <!-- generated: NAME --> ... <!-- /generated -->)"
    )


def check_markers(text: str, where: str = README) -> list[str]:
    """The marker names of ``text``, in order; bad markers (or none): a ValueError."""
    names = [b.name for b in _blocks(text.splitlines(keepends=True), where)]
    if not names:
        raise _no_tables(where)
    return names


def render_page(text: str, docs: Path | Docs, where: str = README) -> str:
    """``text`` with the lines between every marker pair replaced by its table rendered from
    ``docs`` (indented as its opening marker, with that line's line ending). Everything
    outside the markers is kept as it is. Bad markers (or none): a ValueError."""
    d = docs if isinstance(docs, Docs) else Docs(Path(docs))
    lines = text.splitlines(keepends=True)
    blocks = _blocks(lines, where)
    if not blocks:
        raise _no_tables(where)
    out: list[str] = []
    done = 0
    for b in blocks:
        marker = lines[b.start]
        eol = marker[len(marker.rstrip("\r\n")) :]  # a closing marker follows: never empty
        out += lines[done : b.start + 1]
        out += [f"{b.indent}{row}{eol}" for row in render(b.name, d).split("\n")]
        done = b.end
    out += lines[done:]
    return "".join(out)


def page_paths(root: Path) -> list[Path]:
    """The pages under ``root`` that may hold generated tables: ``README.md`` (if there is
    one), then every ``docs/**/*.md`` in sorted order."""
    root = Path(root)
    readme = [root / README] if (root / README).is_file() else []
    return readme + sorted(p for p in (root / DOCS).rglob("*.md") if p.is_file())


def _check_placement(found: dict[Path, list[str]], root: Path) -> None:
    """Every table of TABLES sits exactly once in the pages of ``docs/``, and no page holds a
    table twice; README.md may repeat tables of ``docs/`` (its headline table). Otherwise a
    ValueError naming the table."""
    if not any(found.values()):
        raise _no_tables(f"{root}: README.md and {DOCS}/**/*.md")
    readme = root / README
    for path, names in found.items():
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"{path}: table {twice[0]!r} is generated more than once there")
    for name in TABLES:
        where = [p for p, names in found.items() if p != readme and name in names]
        if not where:
            raise ValueError(
                f"table {name!r} is in no page of {root / DOCS} (every table of "
                "harness.reproduce.tables.TABLES sits in one page; README.md may repeat them)"
            )
        if len(where) > 1:
            raise ValueError(
                f"table {name!r} is generated in more than one page: "
                f"{', '.join(str(p) for p in where)} (each table sits in one page of {DOCS}/)"
            )


def _read_pages(root: Path) -> dict[Path, tuple[str, list[str]]]:
    """Each page's text and marker names (pages without markers included, with none); bad
    markers or a bad placement of the tables: a ValueError."""
    pages = {p: read_text(p, _WHY) for p in page_paths(root)}
    found = {
        p: [b.name for b in _blocks(text.splitlines(keepends=True), str(p))]
        for p, text in pages.items()
    }
    _check_placement(found, Path(root))
    return {p: (pages[p], found[p]) for p in pages}


def page_tables(root: Path) -> dict[Path, list[str]]:
    """Each page under ``root`` (:func:`page_paths`) with the names of its generated tables
    in order (none for most pages), after checking every page's markers and that every table
    has its one page of ``docs/``; anything wrong: a ValueError. Reads no ``results/``."""
    return {p: names for p, (_, names) in _read_pages(Path(root)).items()}


def update_pages(root: Path) -> PagesUpdate:
    """Re-render the generated tables of ``root/README.md`` and of every ``root/docs/**/*.md``
    from ``root/results`` and write back atomically each page that changed. Every page is
    rendered before any is written: a bad marker, a bad placement or a table that cannot be
    rendered writes nothing."""
    root = Path(root)
    docs = Docs(root / "results")
    rendered: dict[Path, tuple[str, str]] = {}
    names: list[str] = []
    for path, (text, found) in _read_pages(root).items():
        if found:
            out = render_page(text, docs, where=str(path))
            check_markers(out, where=str(path))
            rendered[path] = (text, out)
            names += [n for n in found if n not in names]
    changed = [p for p, (text, out) in rendered.items() if out != text]
    for path in changed:
        write_atomic(path, rendered[path][1].encode("utf-8"))
    return PagesUpdate(
        tables=tuple(names),
        pages=tuple(p.relative_to(root) for p in rendered),
        changed=tuple(p.relative_to(root) for p in changed),
    )
