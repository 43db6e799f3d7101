"""The Results tables of README.md and the documentation pages by marker name, rendered from
the JSON in ``results/`` (``lfd-arena regenerate --readme``)."""

from __future__ import annotations

from pathlib import Path

from harness.reproduce.markdown import Docs, Table, read_text
from harness.reproduce.tables_attacks import (
    AS_WRITTEN,
    EVERY_ATTACK,
    GUARD,
    every_attack_margins,
    every_attack_table,
    guard_table,
    with_variant,
)
from harness.reproduce.tables_game import GAME, MOVES, SELF_CHECK, game, moves
from harness.reproduce.tables_sweep import (
    EARLIER,
    HEADLINE,
    HEADLINE_REPORT,
    LOCALIZED,
    PAPER,
    PAPER_REPORT,
    detection_whole,
    partition_repair,
    sweep_at,
    sweep_earlier,
    sweep_headline,
    sweep_paper,
    table1,
)
from harness.reproduce.tables_tournament import (
    AGGREGATE,
    FIGURE3,
    TOURNAMENT,
    curves,
    figure3,
    leaderboard,
    memory,
)

__all__ = ["TABLES", "Docs", "Table", "read_text", "render"]


TABLES: dict[str, Table] = {
    t.name: t
    for t in (
        Table("tournament-leaderboard", (TOURNAMENT,), leaderboard),
        Table("tournament-curves", (TOURNAMENT,), curves),
        Table("tournament-memory", (TOURNAMENT, AGGREGATE), memory),
        Table("figure3", (FIGURE3,), figure3),
        Table("sweep-headline", (HEADLINE, LOCALIZED), sweep_headline),
        Table("partition-repair", (LOCALIZED,), partition_repair),
        Table("detection-whole", (HEADLINE,), detection_whole),
        Table("table1", (HEADLINE, HEADLINE_REPORT), table1),
        Table("sweep-earlier", (EARLIER,), sweep_earlier),
        Table("sweep-paper", (PAPER, PAPER_REPORT), sweep_paper),
        Table("game-every-attack", (GAME, SELF_CHECK), game),
        Table("game-moves", (MOVES,), moves),
        Table(
            "every-attack",
            (EVERY_ATTACK, AS_WRITTEN),
            lambda d: every_attack_table(
                with_variant(
                    sweep_at(d, EVERY_ATTACK),
                    sweep_at(d, AS_WRITTEN),
                    "partition-rule",
                    "as-written",
                )
            ),
        ),
        Table(
            "every-attack-margins",
            (EVERY_ATTACK,),
            lambda d: every_attack_margins(sweep_at(d, EVERY_ATTACK)),
        ),
        Table("guard-every-attack", (GUARD,), lambda d: every_attack_table(sweep_at(d, GUARD))),
        Table("guard-below-trusted", (GUARD,), lambda d: guard_table(sweep_at(d, GUARD))),
    )
}
"""Every generated table of the README by marker name, in the order the README shows them."""


def render(name: str, docs: Path | Docs) -> str:
    """The table ``name`` rendered from ``docs`` (a ``results/`` directory), without a final
    newline. A file it needs that is missing, or lacks a field: a one-line ValueError."""
    table = TABLES.get(name)
    if table is None:
        raise ValueError(f"unknown generated table {name!r}; known: {', '.join(TABLES)}")
    d = docs if isinstance(docs, Docs) else Docs(Path(docs))
    try:
        return "\n".join(table.build(d))
    except (KeyError, IndexError, TypeError, AttributeError, ZeroDivisionError) as exc:
        files = ", ".join(str(d.root / rel) for rel in table.sources)
        raise ValueError(
            f"README table {name!r}: cannot render it from {files}: {type(exc).__name__} {exc}"
        ) from None
