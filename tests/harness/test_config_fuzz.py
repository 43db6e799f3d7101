"""Fuzz ``lfd-arena tournament --config FILE`` (the only command that reads a TOML file).

Real valid configuration files (every field of the defaults, the ``--fast`` preset's
values, the e2e tests' file, with and without a ``[tournament]`` table) are damaged
deterministically (:data:`SEED`): wrong types, values out of range, unknown keys, huge
numbers, NaN and infinities, nested tables and arrays, unicode, and flipped, deleted and
inserted bytes. No tournament is run: each file goes through the parse-and-validate stage
the command runs before anything else (:func:`harness.cli.tournament.config_from_args` on
the real parser's arguments). It must either return a config, or raise a ValueError or
OSError (what ``lfd-arena`` prints as one line with exit 2), within a time and memory
bound; a rejected file then goes through the whole command in process, which must print
exactly one line ``lfd-arena: error: ...``, exit with 2 and write nothing.
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
import time
import tomllib
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from harness.cli.tournament import config_from_args
from harness.tournament.config import TournamentConfig
from tests.recordings.fuzz_run import TIME_LIMIT_S, CaseTimeout, one_parser, run_cli, time_limit

SEED = 34
MEMORY_LIMIT = 16 << 20
"""The most a config file of a few KB may make the validation allocate at once."""


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, Literal):
        return value.text
    raise TypeError(type(value))  # pragma: no cover


@dataclasses.dataclass(frozen=True)
class Literal:
    """TOML text written as it is (a date, a huge integer literal, deep nesting)."""

    text: str


def to_toml(values: dict[str, Any], *, table: bool) -> str:
    lines = ["# a tournament configuration", *(["[tournament]"] if table else [])]
    lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def bases() -> list[tuple[str, dict[str, Any], bool]]:
    """(name, values, under a [tournament] table): real valid configuration files."""
    defaults = TournamentConfig().to_dict()
    fast = TournamentConfig.fast().to_dict()
    return [
        ("defaults", defaults, False),
        ("defaults in [tournament]", defaults, True),
        ("fast preset", fast, True),
        ("e2e", {"rounds": 2, "expert_strategies": ("fixed", "paper")}, True),
        (
            "sparse",
            {
                "seeds": (3, 4),
                "fixed_sigma": 1,
                "reward_only": True,
                "learner_strategies": ("paper", "no-defence"),
            },
            False,
        ),
    ]


_OTHER_TYPES: list[Any] = [
    "text", 7, 2.5, True, ("a", 1), {"x": 1}, Literal("1979-05-27T07:32:00Z"), ()
]  # fmt: skip
_INTS = [-1, 0, 1, 2**31, 2**63, -(2**63), 10**30, Literal("1" + "0" * 5000)]
_FLOATS = [math.nan, math.inf, -math.inf, -0.0, 1e308, 5.0, -1e-300, 1]
_STRINGS = [
    "", "x" * 10_000, "σ-λ", "\u0000", "fixed:nan", "fixed:-0.1", "fixed:1e999", "sb3:",
    "sb3:/nonexistent.zip", "sb3:.", "../escape", "a/b", ".hidden", "\u202eevil", "no-defence",
]  # fmt: skip
_LISTS: list[Any] = [
    (), ("fixed", "fixed"), ("no-defence", "accept-all"), (("fixed",),), ("fixed", 3),
    tuple(range(1000)), (-1,), (10**30,), (math.nan,), ("no-defence", "bogus"),
]  # fmt: skip
_UNKNOWN = [
    "bogus = 1", "Rounds = 3", '"rounds " = 3', "раунды = 3", "[extra]\nx = 1",
    "[tournament.more]\nx = 1", "[[tournament]]\nrounds = 1", "rounds.deep = 1",
]  # fmt: skip
_WHOLE = [
    "", "\ufeffrounds = 2\n", "rounds = 2\nrounds = 3\n", "rounds = ", "= 2",
    'learner_strategies = ["no-defence", "bogus"]', 'learner_strategies = ["no-defence"]',
    "seeds = " + "[" * 10_000 + "]" * 10_000, "seeds = [" + "1, " * 20_000 + "1]",
    "address = " + "{a = " * 3_000 + "1" + "}" * 3_000, "run_id = '''" + "x" * 100_000 + "'''",
    'out = "\\ud800"', "rounds = 0x10", "rounds = 1_000", "fixed_sigma = .5", "rounds = +inf",
]  # fmt: skip


def _typed_mutations(
    values: dict[str, Any], rng: random.Random
) -> Iterator[tuple[str, dict[str, Any]]]:
    """One field changed: another type, and values out of range for its own type."""
    for key, value in values.items():
        wrong = rng.choice([v for v in _OTHER_TYPES if type(v) is not type(value)])
        yield f"{key} = {_toml_value(wrong)[:30]}", {**values, key: wrong}
        pool = (
            _LISTS if isinstance(value, tuple) else
            _FLOATS if isinstance(value, float) else
            _STRINGS if isinstance(value, str) else
            [not value] if isinstance(value, bool) else _INTS
        )  # fmt: skip
        for new in rng.sample(pool, min(3, len(pool))):
            yield f"{key} = {_toml_value(new)[:30]}", {**values, key: new}


def _byte_mutations(text: bytes, rng: random.Random, n: int) -> Iterator[tuple[str, bytes]]:
    for _ in range(n):
        at = rng.randrange(len(text))
        op = rng.choice(("flip", "delete", "insert"))
        if op == "flip":
            buf = bytearray(text)
            buf[at] ^= rng.randrange(1, 256)
            yield f"byte {at} flipped", bytes(buf)
        elif op == "delete":
            k = rng.randint(1, 12)
            yield f"{k} bytes deleted at {at}", text[:at] + text[at + k :]
        else:
            blob = bytes(rng.randrange(256) for _ in range(rng.randint(1, 12)))
            yield f"{len(blob)} bytes inserted at {at}", text[:at] + blob + text[at:]


def build_corpus(seed: int) -> list[tuple[str, bytes]]:
    """(name, file bytes) of every damaged configuration file, in a fixed order."""
    rng = random.Random(seed)
    cases: list[tuple[str, bytes]] = []
    for name, values, table in bases():
        good = to_toml(values, table=table)
        cases.append((f"{name}: valid", good.encode()))
        if name.startswith("defaults"):
            for what, changed in _typed_mutations(values, rng):
                cases.append((f"{name}: {what}", to_toml(changed, table=table).encode()))
        for extra in _UNKNOWN:
            cases.append((f"{name}: + {extra!r}"[:80], (good + extra + "\n").encode()))
        for what, data in _byte_mutations(good.encode(), rng, 12):
            cases.append((f"{name}: {what}", data))
    for text in _WHOLE:
        cases.append((f"whole file {text[:40]!r}", text.encode()))
    cases.append(("invalid UTF-8", b'expert = "\xff\xfe"\n'))
    cases.append(("a NUL byte", b"rounds = 2\x00\n"))
    return [(f"{i:03d} {name}", data) for i, (name, data) in enumerate(cases)]


def _is_toml(data: bytes) -> bool:
    """Whether ``data`` is TOML (read as ``Path.read_text`` reads it: UTF-8, newlines
    translated)."""
    try:
        text = data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
        tomllib.loads(text)
    except (ValueError, RecursionError):
        return False
    return True


def validate(path: Path, *, fast: bool) -> tuple[TournamentConfig | None, BaseException | None]:
    """What ``lfd-arena tournament --config PATH`` does before it runs anything."""
    import harness.cli as cli

    argv = ["tournament", "--config", str(path), *(["--fast"] if fast else [])]
    args = cli.build_parser().parse_args(argv)
    try:
        with time_limit(TIME_LIMIT_S):
            return config_from_args(args), None
    except (Exception, CaseTimeout) as exc:
        return None, exc


CORPUS = build_corpus(SEED)

PARAMS = [pytest.param(i, name, data, id=f"config{i:03d}") for i, (name, data) in enumerate(CORPUS)]


@pytest.fixture(scope="module")
def figures() -> Iterator[dict[str, Any]]:
    fig: dict[str, Any] = {"accepted": 0, "one_line": 0, "max_s": 0.0, "max_bytes": 0}
    with one_parser():
        yield fig
    if fig["accepted"] + fig["one_line"] == len(CORPUS):
        print(
            f"\nconfig fuzz corpus (seed {SEED}): {len(CORPUS)} damaged config files: "
            f"{fig['accepted']} accepted, {fig['one_line']} one-line errors (exit 2); slowest {fig['max_s']:.3f} s, largest traced "
            f"peak {fig['max_bytes'] / 2**20:.1f} MiB"
        )


def test_corpus_is_fixed() -> None:
    assert len(CORPUS) >= 200
    assert build_corpus(SEED) == CORPUS, "the corpus must not depend on anything but the seed"
    assert len({name for name, _ in CORPUS}) == len(CORPUS), "case names must be unique"
    valid = [data for name, data in CORPUS if name.endswith(": valid")]
    assert len(valid) == len(bases())
    # files naming the former learner strategy (a notice on stderr) are in the corpus
    assert any(b"no-defence" in data for _, data in CORPUS)


@pytest.mark.parametrize(("index", "name", "data"), PARAMS)
def test_damaged_config(
    figures: dict[str, Any], tmp_path: Path, index: int, name: str, data: bytes
) -> None:
    path = tmp_path / "config.toml"
    path.write_bytes(data)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        cfg, exc = validate(path, fast=index % 3 == 0)
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    figures["max_s"] = max(figures["max_s"], seconds)
    figures["max_bytes"] = max(figures["max_bytes"], peak)
    assert seconds < TIME_LIMIT_S and peak < MEMORY_LIMIT, (name, seconds, peak)
    if name.endswith(": valid"):
        assert exc is None and isinstance(cfg, TournamentConfig), (name, exc)
    if exc is None:
        figures["accepted"] += 1
        return
    assert isinstance(exc, ValueError | OSError), f"{name}: {type(exc).__name__}: {exc}"
    assert str(exc).strip(), name
    if not _is_toml(data):  # the parser's errors name the file
        assert str(exc).startswith(f"config file {str(path)!r} is not valid TOML: "), (name, exc)
    out = tmp_path / "runs"
    argv = ["tournament", "--config", str(path), "--out", str(out)]
    rc, _, err = run_cli([*argv, *(["--fast"] if index % 3 == 0 else [])])
    lines = err.rstrip("\n").split("\n")
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("lfd-arena: error: "), (name, err)
    assert not out.exists(), name
    figures["one_line"] += 1
