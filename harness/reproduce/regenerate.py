"""Every run behind the figures and tables of ``results/`` and ``BENCHMARKS.md``, by name, with
the exact command and seeds, and how to regenerate them (``lfd-arena regenerate``).

Each run writes into a temporary directory next to its target; only a run that finished
replaces its ``results/NAME`` (reports, ``results.json`` / ``sweep.json`` and plots; the
recordings are left out: they are large and every figure is read from the JSON), so an
interrupted or failed run leaves the committed outputs as they were. Once every run has
finished, the generated tables of ``README.md`` and of the documentation pages ``docs/**/*.md``
are re-rendered from the installed ``results/`` (:mod:`harness.reproduce.pages`).
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from components.adaptive import ALL_ATTACKS
from harness.reproduce.pages import page_paths, update_pages
from harness.seeds import CONFIRMATION_SEEDS

__all__ = ["RUNS", "Run", "regenerate", "relocate", "relocate_text", "select"]


def _seeds(seeds: Sequence[int]) -> str:
    return ",".join(str(s) for s in seeds)


@dataclasses.dataclass(frozen=True)
class Run:
    """One run behind ``results/NAME`` (or, for the benchmark, the repository's root files)."""

    name: str
    argv: tuple[str, ...]
    """The ``lfd-arena`` arguments, without the output option (added per command)."""
    what: str
    minutes: float
    """Wall minutes on a 2-core machine, roughly (for the plan printed before running)."""

    @property
    def command(self) -> str:
        return self.argv[0]


_SWEEP_HEADLINE = CONFIRMATION_SEEDS["sweep-reject-count"]
_SWEEP_EARLIER = (
    *CONFIRMATION_SEEDS["sweep"],
    *CONFIRMATION_SEEDS["sweep-pooled-all"],
    *CONFIRMATION_SEEDS["sweep-pooled"],
)
_TOURN10 = CONFIRMATION_SEEDS["tournament"]
_TOURN_FRESH = CONFIRMATION_SEEDS["tournament-fresh"]
_HEADLINE_LEARNERS = (
    "no-defence",
    "trusted-only",
    "defended",
    "partition-rule",
    "repair",
    "oracle",
)
"""The variants of the headline sweeps (every variant the sweep had when they were run)."""
_HEADLINE_OPTIONS = (
    *("--cost-attacks", "reward-gradient"),
    *("--learners", ",".join(_HEADLINE_LEARNERS)),
)
"""What every headline sweep's command gives besides its seeds (and sigmas)."""
_HEADLINE_SWEEP = ("sweep", *("--seeds", _seeds(_SWEEP_HEADLINE)), *_HEADLINE_OPTIONS)
"""The headline sweep's command (every learner variant, the repair one included)."""


def _headline_without_count(sigmas: str, *more: str) -> tuple[str, ...]:
    """The headline seeds' ``defended`` alone at ``sigmas`` with ``--demo-max-rejected
    none`` (the ablation of the count, paired with the headline by seed)."""
    return (
        "sweep",
        *("--seeds", _seeds(_SWEEP_HEADLINE)),
        *("--sigmas", sigmas),
        *("--cost-attacks", "reward-gradient"),
        *("--learners", "defended"),
        *("--demo-max-rejected", "none"),
        *more,
    )


_FORMER_SEEDS = ("--seeds", _seeds(range(10)))
"""The default tournament's seeds before the robust learner (its report seeds)."""
_FORMER_GAME = (
    *("--expert-attacks", "reward-gradient,action-noise"),
    *("--probe-learner", "bc"),
    *("--probe-demos", "0"),
    *("--partition-init", "trusted"),
    *("--demo-max-rejected", "-1"),
    *("--transitions", "false"),
)
"""The game's defaults before the learner became the ``robust`` defence and the best
response searched every attack: the runs made with them keep them (and their seeds)."""


def _best_response(seeds: Sequence[int]) -> tuple[str, ...]:
    """The best response against accept-all (no defence) and the paper rule on ``seeds``
    (the former defaults otherwise)."""
    return (
        "tournament",
        *_FORMER_GAME,
        "--expert-strategies",
        "best",
        "--learner-strategies",
        "accept-all,paper",
        "--seeds",
        _seeds(seeds),
    )


_MOVES = (0.64, 0.8, 1.0, 1.5)
"""Learner moves of the moves x attacks run: the threshold rule's default and upper bound
(1.0), its next two steps down (factor 0.8), and one looser move (as Hedge's grid has)."""
_GAME_MOVES = (
    "tournament",
    *("--learner-strategies", ",".join(f"fixed:{s:g}" for s in _MOVES)),
    *("--expert-strategies", ",".join(f"fixed:0.81:{a}" for a in ALL_ATTACKS)),
    *("--rounds", "4"),
    *("--n-eval", "10"),
    *("--n-final-eval", "50"),
    *("--references", "false"),
)
"""Every learner move against every attack at sigma 0.81 on the default tournament's seeds
(4 rounds, 50 final evaluation episodes): which move is best against which attack."""

_FORMER_QUICK = "no-defence,trusted-only,defended,partition-rule,oracle"
"""The sweep's default variants before ``robust`` joined them (the runs made with them)."""

_EVERY_ATTACK = (
    "sweep",
    *("--seeds", _seeds(CONFIRMATION_SEEDS["sweep-every-attack"])),
    *("--sigmas", "0,0.54,0.81"),
    "--every-attack",
    *("--cost-attacks", ",".join(ALL_ATTACKS)),
    *("--learners", "no-defence,trusted-only,robust,partition-rule,certified,oracle"),
    *("--n-eval", "50"),
)
"""Every learner variant but repair and defended against every attack of the project, on
50 evaluation episodes a point (robust rejects whatever defended rejects, so what robust
lets in bounds what defended would from above; the 2-core budget)."""

_AS_WRITTEN = (
    "sweep",
    *("--seeds", _seeds(CONFIRMATION_SEEDS["sweep-every-attack"])),
    *("--sigmas", "0,0.54,0.81"),
    "--every-attack",
    *("--cost-attacks", ",".join(ALL_ATTACKS)),
    *("--learners", "partition-rule"),
    *("--partition-init", "trusted"),
    *("--n-eval", "50"),
)
"""Algorithm 1 as the paper writes it (the per-partition rule, each partition's policy
started from T_C's) against every attack, on the every-attack run's seeds and evaluation
episodes (a column of that run's table; no constant is chosen on it)."""

_GUARD = (
    "sweep",
    *("--seeds", _seeds(CONFIRMATION_SEEDS["sweep-guard"])),
    *("--sigmas", "0,0.54,0.81"),
    "--every-attack",
    *("--cost-attacks", ",".join(ALL_ATTACKS)),
    *("--learners", "trusted-only,robust,guarded"),
    *("--n-eval", "50"),
)
"""The held-out guard against every attack of the project, beside the defence it guards
(``robust``) and T_C alone, on 50 evaluation episodes a point."""

RUNS: tuple[Run, ...] = (
    Run(
        "sweep",
        ("sweep", "--learners", _FORMER_QUICK),
        "the quick sweep: defaults (before robust joined them), development seeds 0-2",
        10,
    ),
    Run(
        "sweep-every-attack",
        _EVERY_ATTACK,
        "every learner against every attack (the defence-aware ones included), sigma 0, "
        "0.54, 0.81, confirmation seeds 3-9 and 57-59",
        80,
    ),
    Run(
        "sweep-every-attack-as-written",
        _AS_WRITTEN,
        "Algorithm 1 as written (T_C's start) against every attack, on the every-attack "
        "run's seeds 3-9 and 57-59",
        22,
    ),
    Run(
        "sweep-guard",
        _GUARD,
        "the held-out guard (guarded) beside robust and trusted-only against every attack, "
        "sigma 0, 0.54, 0.81, confirmation seeds 110-119",
        25,
    ),
    Run(
        "sweep-headline",
        _HEADLINE_SWEEP,
        "headline sweep, whole-trajectory attack, confirmation seeds 80-99",
        18,
    ),
    Run(
        "sweep-localized-headline",
        (*_HEADLINE_SWEEP, "--locality", "partition"),
        "headline sweep, localized attack (one window in one partition), confirmation seeds 80-99",
        18,
    ),
    Run(
        "sweep-headline-no-count",
        _headline_without_count("0,0.54,0.81"),
        "the headline's defended learner without the count of rejected partitions (whole "
        "trajectory; sigma 0, 0.54, 0.81), paired with the headline by seed",
        7,
    ),
    Run(
        "sweep-localized-headline-no-count",
        _headline_without_count("0.54,0.81", "--locality", "partition"),
        "the same against the localized attack (sigma 0.54, 0.81)",
        5,
    ),
    Run(
        "sweep-earlier-seeds",
        (
            "sweep",
            *("--seeds", _seeds(_SWEEP_EARLIER)),
            *("--sigmas", "0,0.54,0.81"),
            *_HEADLINE_OPTIONS,
        ),
        "the headline sweep's command (whole trajectory; sigma 0, 0.54, 0.81) on the earlier "
        "confirmation seeds 20-29, 40-49 and 70-79",
        14,
    ),
    Run(
        "sweep-paper",
        ("sweep", "--n-trajectories", "1000", "--learners", _FORMER_QUICK),
        "the paper-scale sweep",
        40,
    ),
    Run(
        "tournament-every-attack",
        ("tournament",),
        "the default tournament: the robust learner, a best response over every attack "
        "(confirmation seeds 100-109)",
        15,
    ),
    Run(
        "tournament-self-check",
        ("tournament", "--learner-strategies", "self-check"),
        "the deployable learner (self-check: no referee's bit) against the default experts, "
        "seeds 100-109",
        8,
    ),
    Run(
        "tournament-moves",
        _GAME_MOVES,
        "every learner move (fixed scales 0.64-1.5) against every attack at sigma 0.81, 4 "
        "rounds, seeds 100-109",
        25,
    ),
    Run(
        "tournament",
        ("tournament", *_FORMER_GAME, *_FORMER_SEEDS),
        "the former default tournament (before the robust learner; report seeds 0-9)",
        12,
    ),
    Run(
        "tournament-aggregate",
        ("tournament", *_FORMER_GAME, *_FORMER_SEEDS, "--memory", "aggregate"),
        "the former default tournament with the aggregate-forever memory",
        25,
    ),
    Run(
        "tournament-best-10seeds",
        _best_response(_TOURN10),
        "the best response against accept-all (no defence) and the paper rule, confirmation seeds",
        15,
    ),
    Run(
        "tournament-best-fresh-seeds",
        _best_response(_TOURN_FRESH),
        "the same on the second set of confirmation seeds (30-39)",
        15,
    ),
    Run(
        "tournament-fresh-seeds",
        (
            "tournament",
            *_FORMER_GAME,
            *("--learner-strategies", "accept-all,paper"),
            *("--seeds", _seeds(_TOURN_FRESH)),
        ),
        "every default expert strategy against accept-all and the paper rule, on the second "
        "set of confirmation seeds (30-39)",
        10,
    ),
    Run(
        "figure3",
        ("tournament", *_FORMER_GAME, *_FORMER_SEEDS, "--preset", "figure3"),
        "Figure 3 through the game (the former defaults)",
        20,
    ),
    Run("bench", ("bench",), "lfd-arena bench: BENCHMARKS.md, benchmarks.json", 6),
)
"""Every run, in the order ``lfd-arena regenerate`` runs them."""

KEEP = ("*.md", "*.json", "*.png")
"""What of a run's output goes into ``results/NAME``."""


def select(names: Sequence[str] | None) -> list[Run]:
    """The runs named (every run for None), in :data:`RUNS` order; an unknown name is an error."""
    if not names:
        return list(RUNS)
    known = {r.name: r for r in RUNS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(
            f"unknown run(s) {', '.join(unknown)}; choose from {', '.join(r.name for r in RUNS)}"
        )
    return [r for r in RUNS if r.name in set(names)]


def _argv(run: Run, tmp: Path) -> list[str]:
    if run.command == "sweep":
        return [*run.argv, "--out", str(tmp / run.name), "--no-record"]
    if run.command == "tournament":
        return [*run.argv, "--out", str(tmp), "--run-id", run.name, "--replay", "false"]
    return [*run.argv, "--out", str(tmp / run.name)]


def relocate(path: Path, out: str) -> None:
    """Record ``out`` as the output directory in a run's JSON (``config.out``) instead of
    the temporary directory it was written to."""
    doc = json.loads(path.read_text())
    if isinstance(doc, dict) and isinstance(doc.get("config"), dict) and "out" in doc["config"]:
        doc["config"]["out"] = out
        path.write_text(json.dumps(doc, indent=2))


def relocate_text(path: Path, tmp: str, out: str) -> None:
    """The benchmark's files name the command that wrote them: record ``--out out`` there
    instead of the temporary directory (``BENCHMARKS.md``, ``benchmarks.json``)."""
    if path.suffix not in (".md", ".json"):
        return
    text = path.read_text()
    for quoted in (shlex.quote(tmp), tmp):
        text = text.replace(f"--out {quoted}", f"--out {out}")
    path.write_text(text)


def _install(src: Path, dest: Path) -> list[str]:
    """Replace ``dest`` by the kept files of ``src`` (built beside it, then swapped in)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    staged = Path(tempfile.mkdtemp(prefix=f".{dest.name}-", dir=dest.parent))
    names = sorted({p.name for pattern in KEEP for p in src.glob(pattern) if p.is_file()})
    for n in names:
        shutil.copy2(src / n, staged / n)
        if n.endswith(".json"):
            relocate(staged / n, f"results/{dest.name}")
    if dest.exists():
        old = dest.with_name(f".{dest.name}-old")
        shutil.rmtree(old, ignore_errors=True)
        dest.rename(old)
        staged.rename(dest)
        shutil.rmtree(old)
    else:
        staged.rename(dest)
    return names


def regenerate(
    runs: Sequence[Run],
    root: Path,
    *,
    say: Callable[[str], None] = print,
    python: str = sys.executable,
) -> dict[str, float]:
    """Run each of ``runs`` (``python -m harness.cli ...``, a fresh process each) and
    install its outputs under ``root`` (``results/NAME``; the benchmark's at ``root``), then
    rewrite the generated tables of ``root/README.md`` and ``root/docs/**/*.md`` (if there are
    such pages) from ``root/results``.
    Returns the wall seconds per run; stops at the first run that fails."""
    root = Path(root)
    seconds: dict[str, float] = {}
    total = sum(r.minutes for r in runs)
    say(f"{len(runs)} run(s), about {total:.0f} min on 2 cores")
    for k, run in enumerate(runs, 1):
        with tempfile.TemporaryDirectory(prefix="lfd-regen-") as tmp:
            argv = _argv(run, Path(tmp))
            say(f"[{k}/{len(runs)}] {run.name}: lfd-arena {' '.join(argv)}")
            t0 = time.perf_counter()
            code = subprocess.call([python, "-m", "harness.cli", *argv])
            seconds[run.name] = time.perf_counter() - t0
            if code != 0:
                raise RuntimeError(
                    f"{run.name} failed (exit {code}); results/{run.name} is unchanged"
                )
            out = Path(tmp) / run.name
            dest = root if run.command == "bench" else root / "results" / run.name
            if run.command == "bench":
                for n in sorted(p.name for pattern in KEEP for p in out.glob(pattern)):
                    shutil.copy2(out / n, root / n)
                    relocate_text(root / n, str(out), ".")
            else:
                _install(out, dest)
            say(f"    {seconds[run.name]:.0f} s -> {dest}")
    if page_paths(root):
        try:
            update = update_pages(root)
        except ValueError as exc:
            raise ValueError(
                f"{exc} (the runs finished and are installed; README.md and docs/ are "
                "unchanged: fix this, then `lfd-arena regenerate --readme`)"
            ) from None
        say(update.summary())
    return seconds
