"""What every generated table is built from: the JSON and reports of a ``results/`` directory
(read once each) and the markdown cells they are written with."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from harness.reporting.formatting import WithInterval
from harness.reporting.formatting import interval as _interval

__all__ = [
    "Doc",
    "Docs",
    "Table",
    "bold",
    "header",
    "ratio",
    "read_text",
    "signed",
    "table_row",
    "variant",
]


Doc = dict[str, Any]


class Docs:
    """The files of a ``results/`` directory, each read once; a missing or unreadable file is a
    one-line ValueError naming it."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._texts: dict[str, str] = {}
        self._docs: dict[str, Doc] = {}

    def text(self, rel: str) -> str:
        if rel not in self._texts:
            self._texts[rel] = read_text(self.root / rel, "a README table is rendered from it")
        return self._texts[rel]

    def json(self, rel: str) -> Doc:
        if rel not in self._docs:
            try:
                doc = json.loads(self.text(rel))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{self.root / rel}: not valid JSON ({exc})") from None
            if not isinstance(doc, dict):
                raise ValueError(f"{self.root / rel}: not a JSON object")
            self._docs[rel] = doc
        return self._docs[rel]


def read_text(path: Path, why: str) -> str:
    """A UTF-8 text file, exactly as stored (no newline translation); a one-line ValueError
    when it is missing or unreadable."""
    try:
        return path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file ({why})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read ({why}): {exc}") from None


@dataclasses.dataclass(frozen=True)
class Table:
    """One generated table of the README: the files under ``results/`` it is read from and the
    function that renders its lines."""

    name: str
    sources: tuple[str, ...]
    build: Callable[[Docs], list[str]]


def table_row(cells: Iterable[str]) -> str:
    """A markdown table row; an empty cell is written ``| |``."""
    return "|" + "".join(f" {c} |" if c else " |" for c in cells)


def header(cells: Sequence[str]) -> list[str]:
    return [table_row(cells), "|" + "---|" * len(cells)]


def signed(st: WithInterval) -> str:
    """A difference with its interval, its sign always shown: ``+50.7 [20.9, 80.5]``."""
    text = _interval(st)
    return text if text.startswith("-") else f"+{text}"


def bold(text: str) -> str:
    return f"**{text}**" if text else text


def ratio(x: float) -> str:
    return "1" if x == 1 else f"{x:.3f}"


VARIANT_NAMES = {"no-defence": "no defence"}
"""How the README names the sweep's learner variants (others: as the sweep names them)."""


def variant(name: str) -> str:
    return VARIANT_NAMES.get(name, name)
