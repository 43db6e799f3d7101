"""``lfd-arena tournament``: every expert strategy against every learner strategy, on Ray."""

from __future__ import annotations

import argparse
import dataclasses
import typing
from typing import Any

from components.experts import allow_unpickle
from harness.cli.loopback import loopback_only
from harness.tournament.config import TOURNAMENT_HINTS, TournamentConfig, load_toml

__all__ = ["config_from_args", "register"]

RUNTIME_FIELDS = ("address", "num_cpus", "max_active", "max_recording_mb", "max_memory_mb")
"""The fields a resumed run may change: where it runs, not what it computes."""


def _flag_type(name: str):
    """The argparse type of a config field's flag (lists are comma-separated)."""
    hint = TOURNAMENT_HINTS[name]
    if typing.get_origin(hint) is tuple:
        (item,) = {a for a in typing.get_args(hint) if a is not Ellipsis}

        def parse(text: str):
            parts = [x for x in text.replace(",", " ").split() if x]
            try:
                return tuple(item(x) for x in parts)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"expected a comma-separated list of {item.__name__}, got {text!r}"
                ) from None

        return parse
    if hint is bool:

        def parse_bool(text: str) -> bool:
            t = text.lower()
            if t in ("1", "true", "yes", "on"):
                return True
            if t in ("0", "false", "no", "off"):
                return False
            raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")

        return parse_bool
    return hint


def add_config_arguments(p: argparse.ArgumentParser) -> None:
    """``--config FILE`` and one flag per field of :class:`TournamentConfig`."""
    p.add_argument("--config", metavar="FILE", help="TOML file with any of the options below")
    for f in dataclasses.fields(TournamentConfig):
        flag = "--" + f.name.replace("_", "-")
        default = f.default
        shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
        p.add_argument(
            flag,
            dest=f.name,
            type=_flag_type(f.name),
            default=None,
            metavar=f.name.upper(),
            help=f"{f.metadata.get('help', '')} (default: {shown!r})",
        )


def config_from_args(args: argparse.Namespace) -> TournamentConfig:
    """The config of the command line: the TOML file (read here, once), then the flags,
    on the chosen preset."""
    values: dict[str, Any] = load_toml(args.config) if getattr(args, "config", None) else {}
    for f in dataclasses.fields(TournamentConfig):
        v = getattr(args, f.name, None)
        if v is not None:
            values[f.name] = v
    if getattr(args, "allow_unpickle", False) and "expert" in values:
        values["expert"] = allow_unpickle(values["expert"])
    if getattr(args, "fast", False):
        return TournamentConfig.fast(**values)
    if getattr(args, "preset", None) == "figure3":
        return TournamentConfig.figure3(**values)
    return TournamentConfig(**values)


def _check_resume(args: argparse.Namespace) -> dict[str, Any]:
    """The runtime overrides of ``--resume``; any other option is an error."""
    given = [
        f.name
        for f in dataclasses.fields(TournamentConfig)
        if getattr(args, f.name, None) is not None and f.name not in RUNTIME_FIELDS
    ]
    if given or args.config or args.fast or args.preset or args.overwrite or args.allow_unpickle:
        flags = [("--" + n.replace("_", "-")) for n in given] + [
            f
            for f, on in (
                ("--config", args.config),
                ("--fast", args.fast),
                ("--preset", args.preset),
                ("--overwrite", args.overwrite),
                ("--allow-unpickle", args.allow_unpickle),
            )
            if on
        ]
        raise ValueError(
            f"--resume continues a run with the configuration in its recording; "
            f"it does not combine with {', '.join(flags)}"
        )
    return {n: getattr(args, n) for n in RUNTIME_FIELDS if getattr(args, n, None) is not None}


def run(args: argparse.Namespace) -> int:
    if args.resume:
        runtime = _check_resume(args)
        address = runtime.get("address")
    else:
        if args.fast and args.preset:
            raise ValueError("--fast and --preset do not combine: choose one")
        cfg = config_from_args(args)
        address = cfg.address
    loopback_only(address)
    from harness.tournament.run import run_tournament  # imports ray: after loopback_only

    if args.resume:
        res = run_tournament(None, progress=not args.quiet, resume=args.resume, runtime=runtime)
        cfg = res.tournament_config()
    else:
        res = run_tournament(cfg, progress=not args.quiet, overwrite=args.overwrite)
    wall = res.run.wall_seconds if res.run else float("nan")
    print(
        f"wrote {res.out}/report.md, results.json"
        + (", tournament.mcap" if cfg.record else "")
        + f" ({len(res.matches)} matches, {wall} s)"
    )
    best = res.leaderboard[0]
    ref = res.references.trusted_only.mean
    print(
        f"best learner strategy: {best.learner} (final reward {best.final_reward.mean:.1f}, "
        f"worst case {best.worst_final_reward:.1f} against {best.worst_expert}); "
        f"trusted-only {ref:.1f}; Nash value {res.nash.value:.1f}"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    tp = sub.add_parser(
        "tournament",
        help="run every expert strategy against every learner strategy on Ray (the main job)",
        description="Play repeated rounds of the expert-vs-learner game for every pair of "
        "strategies and seed, concurrently on Ray (a local instance by default, or the "
        "cluster at --address / RAY_ADDRESS). Writes OUT/RUN-ID/{tournament.mcap, "
        "results.json, report.md, *.png}.",
    )
    add_config_arguments(tp)
    tp.add_argument("--fast", action="store_true", help="tiny preset for tests and smoke runs")
    tp.add_argument(
        "--allow-unpickle",
        action="store_true",
        help="read an --expert sb3:PATH zip with stable-baselines3's own loader (as "
        "--expert sb3-unpickle:PATH), which unpickles the zip and can run code from it: only "
        "for a file you trust that the default, non-unpickling loader refuses",
    )
    tp.add_argument(
        "--preset",
        choices=["figure3"],
        default=None,
        help="figure3: fixed experts at the sigmas of Table 1 (0 .. 0.81) against the "
        "learner strategies; the report plots final reward vs sigma (Figure 3 "
        "through the game)",
    )
    tp.add_argument(
        "--overwrite", action="store_true", help="replace an earlier run with the same id"
    )
    tp.add_argument(
        "--resume",
        metavar="RUN_DIR",
        default=None,
        help="continue an interrupted run (e.g. runs/<id>) from the last completed round "
        "of every match, with the configuration recorded in its tournament.mcap",
    )
    tp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    tp.set_defaults(func=run)
