"""``lfd-arena sweep``: the paper's Table 1 / Figure 3, reward vs sigma_adv per learner variant."""

from __future__ import annotations

import argparse

from harness.cli.loopback import loopback_only

__all__ = ["SWEEP_OPTIONS", "register"]


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected integers separated by commas, got {text!r}"
        ) from None


NONE = "none"
"""What ``--demo-max-rejected none`` parses to (None itself would read as not given)."""


def _count_or_none(text: str) -> int | str:
    if text.strip().lower() == NONE:
        return NONE
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer or 'none', got {text!r}") from None


def _names(text: str) -> tuple[str, ...]:
    return tuple(x for x in text.replace(",", " ").split() if x)


SWEEP_OPTIONS = {
    # field: (flag, type, help)
    "out": ("--out", str, "output directory (default out/sweep)"),
    "sigmas": (
        "--sigmas",
        _floats,
        "comma-separated sigma_adv values (default 0,0.09,0.27,0.36,0.54,0.81)",
    ),
    "seeds": ("--seeds", _ints, "comma-separated seeds (default 0,1,2)"),
    "attack": (
        "--attack",
        str,
        "modification strategy for Table 1: reward-gradient (default), "
        "reward-gradient-swap, state-noise, action-noise, reward-noise, or one that knows "
        "the defence: adaptive-gradient, mimicry, adaptive-state, low-intensity; or a "
        "plug-in, module:Name or an entry point's name (docs/plugins.md)",
    ),
    "cost_attacks": (
        "--cost-attacks",
        _names,
        "attacks compared by cost vs damage (default: reward-gradient, state-noise, "
        "action-noise, reward-noise); with --every-attack every learner faces each",
    ),
    "learners": (
        "--learners",
        _names,
        "learner variants: no-defence, trusted-only, defended, robust (defended + the "
        "transition check), partition-rule, repair, certified (partition aggregation), "
        "guarded (robust, kept only if it passes a held-out part of T_C), oracle (default "
        "no-defence, trusted-only, defended, robust, partition-rule, oracle); or a plug-in "
        "defence, module:Name or an entry point's name (docs/plugins.md)",
    ),
    "expert": (
        "--expert",
        str,
        "'heuristic' (default), 'sb3:PATH' (an SB3 DQN/PPO/A2C MlpPolicy zip, read "
        "without unpickling) or 'sb3-unpickle:PATH' (SB3's own loader, which unpickles the "
        "zip and can run code from it: only for files you trust; see --allow-unpickle) or "
        "'minari:DATASET' (the pool and T_C drawn from a Minari dataset's episodes, by id "
        "or path: docs/minari.md)",
    ),
    "trusted_dataset": (
        "--trusted-dataset",
        str,
        "a Minari dataset (id or path) the learner's T_C is drawn from instead of the "
        "expert's rollouts (docs/minari.md)",
    ),
    "n_trajectories": ("--n-trajectories", int, "demonstrations per point (default 300)"),
    "n_trusted": ("--n-trusted", int, "size of the trusted clean set T_C (default 5)"),
    "n_eval": ("--n-eval", int, "evaluation episodes per point (default 100)"),
    "epochs": ("--epochs", int, "behaviour-cloning epochs (default 15)"),
    "flip_frac": (
        "--flip-frac",
        float,
        "fraction of a modified trajectory's steps altered (default 0.8); with "
        "--locality partition, of the one partition altered",
    ),
    "locality": (
        "--locality",
        str,
        "where an attack alters a trajectory: 'trajectory' (default: spread over all of it) "
        "or 'partition' (one contiguous window inside one of the learner's partitions)",
    ),
    "partition_init": (
        "--partition-init",
        str,
        "where the learner's full fits of its partition policies start: 'pooled' (default: "
        "one policy fitted first on T_C's trajectories whole) or 'trusted' (T_C's policy of "
        "the partition, Algorithm 1 as written)",
    ),
    "demo_max_rejected": (
        "--demo-max-rejected",
        _count_or_none,
        "the defended learner also rejects whole a demonstration of which the per-partition "
        "rule rejects more than this many partitions (default 1; 'none': only the "
        "demonstration-level occupancy threshold)",
    ),
    "workers": (
        "--workers",
        int,
        "learner actors, one CPU each, and the CPUs of the local Ray instance (default 2)",
    ),
    "address": ("--address", str, "run the points on the Ray cluster at ADDR (also RAY_ADDRESS)"),
    "max_recording_mb": (
        "--max-recording-mb",
        int,
        "refuse to start when the recording is estimated above this many MB (default 0: "
        "above the free space where it is written)",
    ),
    "max_memory_mb": (
        "--max-memory-mb",
        int,
        "refuse to start when the driver and actors are estimated to need more than this "
        "many MiB (default 0: more than this machine has available; on a cluster, no bound)",
    ),
}
"""SweepConfig field -> (flag, type, help) of the options of ``lfd-arena sweep``."""


def sweep_config_from_args(args: argparse.Namespace):
    """The sweep configuration of a command line (not ``--resume``)."""
    from harness.sweep.config import SweepConfig

    given = {k: getattr(args, k) for k in SWEEP_OPTIONS if getattr(args, k) is not None}
    given.update({k: None for k, v in given.items() if v == NONE})
    if args.no_record:
        given["record"] = False
    if args.overwrite:
        given["overwrite"] = True
    if args.every_attack:
        given["every_attack"] = True
    if args.allow_unpickle and "expert" in given:
        from components.experts import allow_unpickle

        given["expert"] = allow_unpickle(given["expert"])
    return SweepConfig.fast(**given) if args.fast else SweepConfig(**given)


def run(args: argparse.Namespace) -> int:
    loopback_only(args.address)
    from harness.sweep.run import RESUMABLE, run_sweep  # imports ray: after loopback_only

    given = {k: getattr(args, k) for k in SWEEP_OPTIONS if getattr(args, k) is not None}
    given.update({k: None for k, v in given.items() if v == NONE})
    if args.resume:
        others = [SWEEP_OPTIONS[k][0] for k in given if k not in RESUMABLE] + [
            f
            for f, on in (
                ("--fast", args.fast),
                ("--no-record", args.no_record),
                ("--overwrite", args.overwrite),
                ("--every-attack", args.every_attack),
                ("--allow-unpickle", args.allow_unpickle),
            )
            if on
        ]
        if others:
            raise ValueError(
                f"--resume continues a sweep with the configuration in its "
                f"recording; it does not combine with {', '.join(others)}"
            )
        res = run_sweep(
            None,
            progress=not args.quiet,
            resume=args.resume,
            runtime={k: v for k, v in given.items() if k in RESUMABLE},
        )
        print(
            f"wrote {args.resume}/sweep.json, {args.resume}/report.md ({len(res.points)} "
            f"points, {res.resumed_points or 0} of them kept from the interrupted run, "
            f"{res.wall_seconds} s)"
        )
        return 0
    cfg = sweep_config_from_args(args)
    res = run_sweep(cfg, progress=not args.quiet)
    print(
        f"wrote {cfg.out}/sweep.json, {cfg.out}/report.md ({len(res.points)} points, "
        f"{res.wall_seconds} s)"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="reproduce Table 1 / Figure 3: reward vs sigma_adv for each learner variant",
        description="For each seed and sigma_adv: generate clean demonstrations, attack them, "
        "train each learner variant and evaluate it. Writes DIR/sweep.json, DIR/report.md, "
        "DIR/reward_vs_sigma.png and DIR/sweep.mcap.",
    )
    for field, (flag, typ, help_) in SWEEP_OPTIONS.items():
        p.add_argument(flag, dest=field, type=typ, default=None, help=help_)
    p.add_argument(
        "--fast", action="store_true", help="tiny preset for tests and smoke runs (< 1 min)"
    )
    p.add_argument("--no-record", action="store_true", help="do not write DIR/sweep.mcap")
    p.add_argument(
        "--every-attack",
        action="store_true",
        help="every learner variant faces every attack of --attack and --cost-attacks (not "
        "only --attack); the report gives each variant's worst case over attacks",
    )
    p.add_argument(
        "--allow-unpickle",
        action="store_true",
        help="read an --expert sb3:PATH zip with stable-baselines3's own loader (as "
        "--expert sb3-unpickle:PATH), which unpickles the zip and can run code from it: only "
        "for a file you trust that the default, non-unpickling loader refuses",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an earlier sweep in DIR")
    p.add_argument(
        "--resume",
        metavar="DIR",
        default=None,
        help="continue an interrupted sweep (e.g. stopped by a full disk) in DIR from "
        "its recording: its configuration and completed points are kept; only "
        "--address, --workers and the --max-* bounds may be given with it",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
