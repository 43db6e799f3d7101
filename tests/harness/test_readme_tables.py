"""The generated tables of README.md and docs/ are what results/ gives; `lfd-arena regenerate
--readme` rewrites them."""

from __future__ import annotations

import json
import shutil
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from harness.cli import main
from harness.reproduce.pages import check_markers, page_paths, page_tables, render_page
from harness.reproduce.tables import TABLES, render
from harness.sweep import config as sweep_config

REPO = Path(__file__).resolve().parents[2]


def _text(path: Path) -> str:
    return path.read_bytes().decode("utf-8")


def _pages(root: Path) -> dict[str, str]:
    """Every page under ``root`` (README.md, docs/**/*.md) by its path relative to ``root``."""
    return {p.relative_to(root).as_posix(): _text(p) for p in page_paths(root)}


def _tables(root: Path) -> dict[str, list[str]]:
    """The generated tables' names of every page that has any, by page."""
    found = page_tables(root)
    return {p.relative_to(root).as_posix(): names for p, names in found.items() if names}


def _holding(root: Path, name: str) -> str:
    """The one page of docs/ that holds the table ``name``."""
    (rel,) = [r for r, names in _tables(root).items() if r != "README.md" and name in names]
    return rel


def _project(tmp_path: Path) -> Path:
    """A copy of the repository's pages (README.md, docs/**/*.md), pyproject.toml and every
    results file a table reads."""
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


def _render_all(root: Path) -> dict[str, str]:
    """Every page that holds generated tables, rendered from ``root/results``."""
    pages = _pages(root)
    return {rel: render_page(pages[rel], root / "results", rel) for rel in _tables(root)}


def _edit(root: Path, rel: str, change: Callable[[dict[str, Any]], None]) -> None:
    path = root / "results" / rel
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc, indent=2))


def _changed_cells(before: str, after: str) -> list[tuple[int, str, str]]:
    """(line number, old cell, new cell) of every table cell that differs."""
    old, new = before.split("\n"), after.split("\n")
    assert len(old) == len(new), "the rendered page has other lines than before"
    out = []
    for k, (a, b) in enumerate(zip(old, new, strict=True), 1):
        if a != b:
            ca, cb = a.split(" | "), b.split(" | ")
            assert len(ca) == len(cb), f"line {k}: other cells than before:\n{a}\n{b}"
            out += [(k, x, y) for x, y in zip(ca, cb, strict=True) if x != y]
    return out


def _set(rows: str, key: tuple[Any, ...], field: str, value: Any) -> Callable[[dict], None]:
    """Sets ``field`` of the one entry of a sweep's ``rows`` whose (sigma, learner), or for
    ``paired`` (sigma, a, b), is ``key``."""
    names = ("sigma", "a", "b") if rows == "paired" else ("sigma", "learner")

    def apply(doc: dict[str, Any]) -> None:
        hits = [r for r in doc[rows] if tuple(r[n] for n in names) == key]
        assert len(hits) == 1, (rows, key)
        hits[0][field] = value

    return apply


def _all_cells(before: dict[str, str], after: dict[str, str]) -> list[tuple[str, str, str]]:
    """(page, old cell, new cell) of every table cell that differs, over every page."""
    assert before.keys() == after.keys()
    return [(rel, o, n) for rel in before for _, o, n in _changed_cells(before[rel], after[rel])]


# --- (a) the committed pages are what the committed results/ give


def test_every_table_sits_in_one_page_and_the_readme_repeats_one():
    """Every table of TABLES is generated exactly once in the pages of docs/ (the site is
    complete without the README); README.md holds exactly one of them again, its headline."""
    tables = _tables(REPO)
    docs = Counter(n for rel, names in tables.items() if rel != "README.md" for n in names)
    assert docs == Counter(list(TABLES)), "every table has its markers once in docs/"
    readme = tables.get("README.md", [])
    assert len(readme) == 1 and readme[0] in TABLES, "README.md has one headline table"


def test_the_pages_are_what_results_gives():
    pages = _pages(REPO)
    assert "README.md" in pages and any(rel.startswith("docs/") for rel in pages)
    for rel, text in pages.items():  # every page's markers are checked, tables or none
        names = [b for b in text.splitlines() if b.lstrip().startswith("<!-- generated: ")]
        assert len(names) == len(_tables(REPO).get(rel, [])), rel
    for rel, rendered in _render_all(REPO).items():
        assert rendered == pages[rel], (
            f"{rel}: generated tables differ from results/: run `lfd-arena regenerate --readme`"
        )


def _headline_row() -> tuple[str, str]:
    """The first row of the README's headline table, and that row with its first digit after
    the row's label changed."""
    (name,) = _tables(REPO)["README.md"]
    row = render(name, REPO / "results").split("\n")[2]
    label, rest = row.split(" | ", 1)
    k = next(i for i, ch in enumerate(rest) if ch.isdigit())
    return row, f"{label} | {rest[:k]}{'2' if rest[k] == '1' else '1'}{rest[k + 1 :]}"


@pytest.mark.parametrize("page", ["docs", "README.md"])
def test_a_hand_edit_of_a_generated_number_is_caught(page):
    if page == "docs":
        rel = _holding(REPO, "sweep-headline")
        row = "| 0.81 | localized | 210.2 [195.0, 225.4] |"
        edited = "| 0.81 | localized | 230.2 [195.0, 225.4] |"
    else:
        rel, (row, edited) = page, _headline_row()
    text = _text(REPO / rel)
    assert text.count(row) == 1 and edited != row
    changed = text.replace(row, edited)
    assert render_page(changed, REPO / "results", rel) == text != changed


# --- (b) a number changed in a docs JSON changes exactly its cell

_CASES = {
    "tournament curve": (
        "tournament/results.json",
        lambda d: d["curves"]["hedge"]["mean"].__setitem__(3, 123.4),
        "196",
        "123",
    ),
    "tournament difference": (
        "tournament/results.json",
        lambda d: d["leaderboard"][1]["minus_trusted_only"].__setitem__("mean", -9.96),
        "+23.2 [-8.6, 55.0]",
        "-10.0 [-8.6, 55.0]",
    ),
    "aggregate against an expert": (
        "tournament-aggregate/results.json",
        lambda d: d["leaderboard"][1]["against"]["best"]["per_seed"].update(
            dict.fromkeys(d["leaderboard"][1]["against"]["best"]["per_seed"], 77.7)
        ),
        "167.6 (vs `paper` 221.9, vs `best` 93.2)",
        "167.6 (vs `paper` 221.9, vs `best` 77.7)",
    ),
    "figure 3": (
        "figure3/results.json",
        lambda d: d["leaderboard"][1]["against"]["fixed:0.09"].__setitem__("mean", 111.1),
        "237.3",
        "111.1",
    ),
    "headline variant": (
        "sweep-localized-headline/sweep.json",
        _set("over_seeds", (0.81, "oracle"), "mean", 230.04),
        "231.7 [226.7, 236.6]",
        "230.0 [226.7, 236.6]",
    ),
    "headline trusted-only no longer as clean": (
        "sweep-headline/sweep.json",
        _set("over_seeds", (0.54, "trusted-only"), "mean", 170.0),
        "195.8",
        "170.0 [178.2, 213.4]",
    ),
    "headline paired difference": (
        "sweep-headline/sweep.json",
        _set("paired", (0.54, "defended", "no-defence"), "mean", 300.0),
        "+430.2 [324.0, 536.4]",
        "+300.0 [324.0, 536.4]",
    ),
    "table 1 pooled max": (
        "sweep-headline/sweep.json",
        lambda d: next(
            p for p in d["points"] if p["sigma"] == 0.27 and p["learner"] == "no-defence"
        ).__setitem__("max", 400.0),
        "323.5",
        "400.0",
    ),
    "earlier seeds, one set's oracle": (
        "sweep-earlier-seeds/sweep.json",
        lambda d: [
            p.__setitem__("mean", 200.0)
            for p in d["points"]
            if p["sigma"] == 0.54 and p["learner"] == "oracle" and 40 <= p["seed"] <= 49
        ],
        "234.5 [227.8, 241.3]",
        "200.0 [200.0, 200.0]",  # every seed of 40-49 at 200: no spread
    ),
    "paper scale": (
        "sweep-paper/sweep.json",
        _set("over_seeds", (0.27, "oracle"), "ci95", [1.0, 2.0]),
        "228.9 [211.6, 246.1]",
        "228.9 [1.0, 2.0]",
    ),
    "partition repair": (
        "sweep-localized-headline/sweep.json",
        _set("detection", (0.36, "defended"), "recall", 0.5),
        "0.405 / 0.811 / 0.130",
        "0.405 / 0.500 / 0.130",
    ),
}


@pytest.mark.parametrize("case", list(_CASES))
def test_a_number_changed_in_docs_changes_exactly_its_cell(tmp_path, case):
    rel, change, old, new = _CASES[case]
    root = _project(tmp_path)
    before = _render_all(root)
    _edit(root, rel, change)
    changed = _all_cells(before, _render_all(root))
    assert [(o.strip("| "), n.strip("| ")) for _, o, n in changed] == [(old, new)]


def test_the_memory_table_compares_on_the_seeds_both_runs_played(tmp_path):
    """A seed only the default run played changes none of the memory table's cells (the
    other tables read it), and a run that shares no seed with the aggregate one is refused."""
    root = _project(tmp_path)
    before = render("tournament-memory", root / "results")

    def extra_seed(doc: dict[str, Any]) -> None:
        doc["config"]["seeds"].append(99)
        for row in doc["leaderboard"]:  # each mean over all its seeds, as a run writes it
            for stat in (row["final_reward"], *row["against"].values()):
                stat["per_seed"]["99"] = 1000.0
                stat["mean"] = sum(stat["per_seed"].values()) / len(stat["per_seed"])

    _edit(root, "tournament/results.json", extra_seed)
    assert render("tournament-memory", root / "results") == before

    def other_seeds(doc: dict[str, Any]) -> None:
        doc["config"]["seeds"] = [99]

    _edit(root, "tournament/results.json", other_seeds)
    with pytest.raises(ValueError, match="share no seed"):
        render("tournament-memory", root / "results")


def test_the_earlier_seeds_table_has_a_row_pair_per_confirmation_set_in_the_run():
    """One row per (set, sigma > 0) of the confirmation sets the run's seeds fall in, in the
    order of harness.reproduce.tables._EARLIER_SETS; a set the run did not play has none."""
    from harness.seeds import CONFIRMATION_SEEDS

    doc = json.loads((REPO / "results" / "sweep-earlier-seeds" / "sweep.json").read_text())
    seeds = doc["config"]["seeds"]
    rows = render("sweep-earlier", REPO / "results").split("\n")[2:]
    sets = [
        n
        for n in ("sweep", "sweep-pooled-all", "sweep-pooled")
        if set(CONFIRMATION_SEEDS[n]) & set(seeds)
    ]
    sigmas = sorted({p["sigma"] for p in doc["points"] if p["sigma"] > 0})
    assert len(rows) == len(sets) * len(sigmas)
    labels = [r.split(" | ")[0].strip("| ") for r in rows]
    expected = []
    for n in sets:
        group = [k for k in seeds if k in CONFIRMATION_SEEDS[n]]
        expected += [f"{min(group)}-{max(group)}"] * len(sigmas)
    assert labels == expected


def test_a_set_the_earlier_run_did_not_play_has_no_rows(tmp_path):
    root = _project(tmp_path)
    before = render("sweep-earlier", root / "results").split("\n")

    def drop_70s(doc: dict[str, Any]) -> None:
        doc["config"]["seeds"] = [k for k in doc["config"]["seeds"] if not 70 <= k <= 79]

    _edit(root, "sweep-earlier-seeds/sweep.json", drop_70s)
    after = render("sweep-earlier", root / "results").split("\n")
    assert after == [r for r in before if not r.startswith("| 70-79 |")] != before


# --- (c) a new learner variant in a sweep is a new column


def _add_variant(root: Path, name: str, offset: float) -> None:
    """A learner variant ``name`` in both headline sweeps: ``defended`` plus ``offset``."""

    def change(doc: dict[str, Any]) -> None:
        extra = [
            {**r, "learner": name, "mean": r["mean"] + offset}
            for r in doc["over_seeds"]
            if r["learner"] == "defended"
        ]
        doc["over_seeds"] += extra
        doc["config"]["learners"].append(name)

    for rel in ("sweep-headline/sweep.json", "sweep-localized-headline/sweep.json"):
        _edit(root, rel, change)


def _columns(table: str) -> list[list[str]]:
    """The cells of every row of a rendered table but its delimiter row."""
    lines = table.split("\n")
    assert lines[1] == "|" + "---|" * (lines[0].count(" | ") + 1)
    return [line.strip("|").strip().split(" | ") for k, line in enumerate(lines) if k != 1]


def test_a_new_learner_variant_adds_a_headline_column_in_the_order_of_learners(
    tmp_path, monkeypatch
):
    root = _project(tmp_path)
    before = _columns(render("sweep-headline", root / "results"))
    _add_variant(root, "variant-y", 1.0)
    known = list(sweep_config.LEARNERS)
    k = known.index("partition-rule") + 1
    monkeypatch.setattr(sweep_config, "LEARNERS", (*known[:k], "variant-y", *known[k:]))
    after = _columns(render("sweep-headline", root / "results"))
    # the variants the docs' run has (no-defence is headed "no defence")
    present = [n for n in known if n.replace("no-defence", "no defence") in before[0]]
    at = present.index("partition-rule") + 1
    col = 2 + at  # sigma, attack form, then the variants present
    assert after[0][col - 1 : col + 2] == ["partition-rule", "variant-y", present[at]]
    assert [row[:col] + row[col + 1 :] for row in after] == before
    assert after[1][col] == "227.7 [218.6, 234.8]"  # defended's mean + 1 at sigma 0


def test_a_variant_not_in_learners_comes_after_them(tmp_path):
    root = _project(tmp_path)
    before = _columns(render("sweep-headline", root / "results"))
    _add_variant(root, "variant-x", -1.0)
    after = _columns(render("sweep-headline", root / "results"))
    col = before[0].index("defended - trusted-only")
    assert after[0][col - 1 : col + 2] == ["oracle", "variant-x", "defended - trusted-only"]
    assert [row[:col] + row[col + 1 :] for row in after] == before
    assert after[3][col] == "225.3 [215.7, 236.9]"  # defended's mean - 1 at sigma 0.81


# --- (d) bad markers

_TABLE = "| x |\n|---|\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (f"<!-- generated: nope -->\n{_TABLE}<!-- /generated -->\n", "unknown marker 'nope'"),
        (f"a\n<!-- generated: figure3 -->\n{_TABLE}", "'figure3' .*never closed"),
        (
            f"<!-- generated: figure3 -->\n<!-- generated: table1 -->\n{_TABLE}"
            "<!-- /generated -->\n",
            "'figure3' .*not closed .*'table1'",
        ),
        (f"{_TABLE}<!-- /generated -->\n", "line 3: <!-- /generated --> closes no marker"),
        (f"<!-- generated:figure3 -->\n{_TABLE}<!-- /generated -->\n", "malformed marker"),
        ("# no tables here\n", "no generated tables"),
    ],
)
def test_bad_markers_are_a_value_error_naming_them(text, message):
    with pytest.raises(ValueError, match=message):
        check_markers(text)
    with pytest.raises(ValueError, match=message):
        render_page(text, REPO / "results")


def test_a_missing_field_is_a_one_line_error_naming_the_table(tmp_path):
    root = _project(tmp_path)
    _edit(root, "figure3/results.json", lambda d: d.pop("leaderboard"))
    with pytest.raises(ValueError, match=r"README table 'figure3'.*figure3/results\.json"):
        render("figure3", root / "results")


# --- (e) the command


def _between(text: str, inside: str) -> str:
    """``text`` with every generated table replaced by ``inside``."""
    out, skip = [], False
    for line in text.splitlines(keepends=True):
        if "<!-- /generated -->" in line:
            skip = False
        if not skip:
            out.append(line)
        if "<!-- generated: " in line and line.lstrip().startswith("<!--"):
            skip = True
            out.append(line[: len(line) - len(line.lstrip())] + inside)
    return "".join(out)


def _files(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (but results/) by its relative path, with its bytes."""
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.relative_to(root).parts[0] != "results"
    }


def test_regenerate_readme_rewrites_the_tables_and_nothing_else(tmp_path, capsys):
    root = _project(tmp_path)
    tail = "\r\na line with CRLF and trailing blanks  \t\r\nno final newline"
    holding = _tables(root)
    assert "README.md" in holding and len(holding) > 1
    expected = {}
    for rel in holding:
        page = root / rel
        expected[rel] = (_text(page) + tail).encode("utf-8")
        stale = _between(_text(page), "| stale | table |\n|---|---|\n| 1 | 2 |\n") + tail
        assert stale.encode("utf-8") != expected[rel]
        page.write_bytes(stale.encode("utf-8"))
    before = _files(root)
    assert main(["regenerate", "--readme", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    assert f"{len(TABLES)} generated table(s) in {len(holding)} page(s): rewritten" in out
    assert all(rel in out for rel in holding)
    after = _files(root)
    assert after == {**before, **expected}  # the pages' tables, nothing else, no stray file
    assert main(["regenerate", "--readme", "--root", str(root)]) == 0
    assert "unchanged" in capsys.readouterr().out
    assert _files(root) == after


def test_regenerate_readme_follows_a_changed_json(tmp_path):
    root = _project(tmp_path)
    before = _pages(root)
    _edit(root, "figure3/results.json", lambda d: d["references"]["trusted_only"].update(mean=150))
    assert main(["regenerate", "--readme", "--root", str(root)]) == 0
    changed = _all_cells(before, _pages(root))
    assert [(o, n) for _, o, n in changed] == [("163.1", "150.0")]
    assert [rel for rel, _, _ in changed] == [_holding(root, "figure3")]


def _strip_markers(root: Path) -> None:
    """Every page's generated tables left as plain text, without their markers."""
    for rel in _tables(root):
        text = _text(root / rel)
        kept = [line for line in text.splitlines(keepends=True) if "generated" not in line]
        (root / rel).write_text("".join(kept))


def _move_table(name: str, into: str) -> Callable[[Path], None]:
    """Copies the block of table ``name`` from its page of docs/ to the page ``into``."""

    def damage(root: Path) -> None:
        text = _text(root / _holding(root, name))
        i = text.index(f"<!-- generated: {name} -->")
        block = text[i : text.index("<!-- /generated -->", i) + len("<!-- /generated -->")]
        (root / into).write_text(_text(root / into) + "\n" + block + "\n")

    return damage


def _unmark(name: str) -> Callable[[Path], None]:
    """Table ``name``'s page of docs/ without that table's two markers (its rows kept)."""

    def damage(root: Path) -> None:
        page = root / _holding(root, name)
        lines = _text(page).splitlines(keepends=True)
        i = next(k for k, line in enumerate(lines) if f"<!-- generated: {name} -->" in line)
        j = next(k for k in range(i, len(lines)) if "<!-- /generated -->" in lines[k])
        page.write_text("".join(lines[:i] + lines[i + 1 : j] + lines[j + 1 :]))

    return damage


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (_strip_markers, "no generated tables"),
        (lambda r: (r / "results" / "figure3" / "results.json").unlink(), "figure3/results.json"),
        (
            lambda r: (r / "results" / "tournament" / "results.json").write_text("{"),
            "not valid JSON",
        ),
        (_unmark("table1"), "table 'table1' is in no page of"),
        (_move_table("figure3", "docs/status.md"), "'figure3' is generated in more than one"),
        (
            _move_table("every-attack-margins", "README.md"),
            "'every-attack-margins' is generated more than once there",
        ),
        (
            lambda r: (r / "docs" / "status.md").write_text("<!-- generated: nope -->\n"),
            "status.md: unknown marker 'nope'",
        ),
        (
            lambda r: (r / "docs" / "testing.md").write_text("<!--generated: figure3 -->\n"),
            "testing.md: line 1: malformed marker",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, damage, message):
    root = _project(tmp_path)
    damage(root)
    before = _files(root)
    assert main(["regenerate", "--readme", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd-arena: error: ") and message in err[0]
    assert _files(root) == before


def test_readme_takes_no_only_and_has_help(tmp_path, capsys):
    assert main(["regenerate", "--readme", "--only", "sweep", "--root", str(tmp_path)]) == 2
    assert "--readme runs nothing" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["regenerate", "--help"])
    assert exit_.value.code == 0
    assert "--readme" in capsys.readouterr().out


def _fake_run(changed_mean: float, calls: list[list[str]]) -> Callable[[list[str]], int]:
    """Stands in for ``python -m harness.cli tournament ...``: writes the committed
    figure3 run with trusted-only's mean changed."""

    def call(cmd: list[str]) -> int:
        calls.append(cmd)
        out = Path(cmd[cmd.index("--out") + 1]) / cmd[cmd.index("--run-id") + 1]
        out.mkdir(parents=True)
        doc = json.loads((REPO / "results" / "figure3" / "results.json").read_text())
        doc["references"]["trusted_only"]["mean"] = changed_mean
        (out / "results.json").write_text(json.dumps(doc))
        (out / "report.md").write_text("# lfd-arena tournament\n")
        return 0

    return call


def test_regenerate_rewrites_the_tables_after_its_runs(tmp_path, monkeypatch):
    import harness.reproduce.regenerate as regen

    root = _project(tmp_path)
    before = _pages(root)
    calls: list[list[str]] = []
    monkeypatch.setattr(regen.subprocess, "call", _fake_run(160.0, calls))
    said: list[str] = []
    run = next(r for r in regen.RUNS if r.name == "figure3")
    regen.regenerate([run], root, say=said.append)
    assert len(calls) == 1
    changed = _all_cells(before, _pages(root))
    assert [(o, n) for _, o, n in changed] == [("163.1", "160.0")]
    page = _holding(root, "figure3")
    assert any(s.endswith(f"rewritten {page}") for s in said), said


@pytest.mark.parametrize("page", ["README.md", "docs/status.md"])
def test_regenerate_refuses_bad_markers_before_running_anything(
    tmp_path, monkeypatch, capsys, page
):
    import harness.reproduce.regenerate as regen

    root = _project(tmp_path)
    (root / page).write_text("<!-- generated: figure3 -->\n| x |\n")
    calls: list[list[str]] = []
    monkeypatch.setattr(regen.subprocess, "call", _fake_run(160.0, calls))
    assert main(["regenerate", "--only", "figure3", "--root", str(root)]) == 2
    err = capsys.readouterr().err
    assert "'figure3'" in err and page in err and calls == []
