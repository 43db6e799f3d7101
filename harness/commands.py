"""Subcommands of ``lfd-arena`` owned by the harness: ``sweep`` and ``train-expert``."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected integers separated by commas, got {text!r}") from None


def _names(text: str) -> tuple[str, ...]:
    return tuple(x for x in text.replace(",", " ").split() if x)


SWEEP_OPTIONS = {
    # field: (flag, type, help)
    "out": ("--out", str, "output directory (default out/sweep)"),
    "sigmas": ("--sigmas", _floats, "comma-separated sigma_adv values (default 0,0.09,0.27,0.36,0.54,0.81)"),
    "seeds": ("--seeds", _ints, "comma-separated seeds (default 0,1,2)"),
    "attack": ("--attack", str, "modification strategy for Table 1: reward-gradient (default), "
               "reward-gradient-swap, state-noise, action-noise, reward-noise"),
    "cost_attacks": ("--cost-attacks", _names, "attacks compared by cost vs damage (default: all but the swap)"),
    "learners": ("--learners", _names, "learner variants (default all): no-defence, trusted-only, defended, oracle"),
    "expert": ("--expert", str, "'heuristic' (default) or 'sb3:PATH'; an SB3 zip is unpickled "
               "when loaded: only load files you trust"),
    "n_trajectories": ("--n-trajectories", int, "demonstrations per point (default 300)"),
    "n_trusted": ("--n-trusted", int, "size of the trusted clean set T_C (default 5)"),
    "n_eval": ("--n-eval", int, "evaluation episodes per point (default 100)"),
    "epochs": ("--epochs", int, "behaviour-cloning epochs (default 15)"),
    "flip_frac": ("--flip-frac", float, "fraction of a modified trajectory's steps altered (default 0.8)"),
    "workers": ("--workers", int, "learner actors, one CPU each, and the CPUs of the local Ray instance (default 2)"),
    "address": ("--address", str, "run the points on the Ray cluster at ADDR (also RAY_ADDRESS)"),
}


def _sweep(args: argparse.Namespace) -> int:
    from harness.sweep import RESUMABLE, SweepConfig, run_sweep

    given = {k: getattr(args, k) for k in SWEEP_OPTIONS if getattr(args, k) is not None}
    if args.resume:
        others = [SWEEP_OPTIONS[k][0] for k in given if k not in RESUMABLE] + [
            f for f, on in (("--fast", args.fast), ("--no-record", args.no_record),
                            ("--overwrite", args.overwrite)) if on]
        if others:
            raise ValueError(f"--resume continues a sweep with the configuration in its "
                             f"recording; it does not combine with {', '.join(others)}")
        doc = run_sweep(None, progress=not args.quiet, resume=args.resume,
                        runtime={k: v for k, v in given.items() if k in RESUMABLE})
        print(f"wrote {args.resume}/sweep.json, {args.resume}/report.md ({len(doc['points'])} "
              f"points, {doc.get('resumed_points', 0)} of them kept from the interrupted run, "
              f"{doc['wall_seconds']} s)")
        return 0
    if args.no_record:
        given["record"] = False
    if args.overwrite:
        given["overwrite"] = True
    cfg = SweepConfig.fast(**given) if args.fast else SweepConfig(**given)
    doc = run_sweep(cfg, progress=not args.quiet)
    print(f"wrote {cfg.out}/sweep.json, {cfg.out}/report.md ({len(doc['points'])} points, "
          f"{doc['wall_seconds']} s)")
    return 0


def _train_expert(args: argparse.Namespace) -> int:
    from harness.train_expert import train_expert

    path, stats = train_expert(
        algo=args.algo, out=args.out, timesteps=args.timesteps, seed=args.seed,
        n_eval=args.n_eval, overwrite=args.overwrite, progress=not args.quiet,
    )
    print(f"saved {path}; evaluation over {stats.episodes} episodes: mean {stats.mean:.1f} "
          f"(95% CI {stats.ci95[0]:.1f}..{stats.ci95[1]:.1f})")
    return 0


def _tournament(args: argparse.Namespace) -> int:
    from harness.config import config_from_args
    from harness.tournament import run_tournament

    if args.resume:
        import dataclasses

        from harness.config import TournamentConfig

        allowed = {"address", "num_cpus", "max_active"}
        given = [f.name for f in dataclasses.fields(TournamentConfig)
                 if getattr(args, f.name, None) is not None and f.name not in allowed]
        if given or args.config or args.fast or args.preset or args.overwrite:
            flags = [("--" + n.replace("_", "-")) for n in given] + [
                f for f, on in (("--config", args.config), ("--fast", args.fast),
                                ("--preset", args.preset), ("--overwrite", args.overwrite)) if on]
            raise ValueError(f"--resume continues a run with the configuration in its recording; "
                             f"it does not combine with {', '.join(flags)}")
        runtime = {n: getattr(args, n) for n in allowed if getattr(args, n, None) is not None}
        res = run_tournament(None, progress=not args.quiet, resume=args.resume, runtime=runtime)
        cfg = TournamentConfig.from_dict(res["config"])
    else:
        if args.fast and args.preset:
            raise ValueError("--fast and --preset do not combine: choose one")
        cfg = config_from_args(args)
        res = run_tournament(cfg, progress=not args.quiet, overwrite=args.overwrite)
    print(f"wrote {res['out']}/report.md, results.json"
          + (", tournament.mcap" if cfg.record else "")
          + f" ({len(res['matches'])} matches, {res['wall_seconds']} s)")
    best = res["leaderboard"][0]
    ref = res["references"]["trusted_only"]["mean"]
    print(f"best learner strategy: {best['learner']} (final reward {best['final_reward']['mean']:.1f}, "
          f"worst case {best['worst_final_reward']:.1f} against {best['worst_expert']}); "
          f"trusted-only {ref:.1f}; Nash value {res['nash']['value']:.1f}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the harness's subcommands to the top-level parser."""
    from harness.config import add_config_arguments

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
    tp.add_argument("--preset", choices=["figure3"], default=None,
                    help="figure3: fixed experts at the sigmas of Table 1 (0 .. 0.81) against the "
                    "learner strategies; the report plots final reward vs sigma (Figure 3 "
                    "through the game)")
    tp.add_argument("--overwrite", action="store_true", help="replace an earlier run with the same id")
    tp.add_argument("--resume", metavar="RUN_DIR", default=None,
                    help="continue an interrupted run (e.g. runs/<id>) from the last completed round "
                    "of every match, with the configuration recorded in its tournament.mcap")
    tp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    tp.set_defaults(func=_tournament)

    p = sub.add_parser(
        "sweep",
        help="reproduce Table 1 / Figure 3: reward vs sigma_adv for each learner variant",
        description="For each seed and sigma_adv: generate clean demonstrations, attack them, "
        "train each learner variant and evaluate it. Writes DIR/sweep.json, DIR/report.md, "
        "DIR/reward_vs_sigma.png and DIR/sweep.mcap.",
    )
    for field, (flag, typ, help_) in SWEEP_OPTIONS.items():
        p.add_argument(flag, dest=field, type=typ, default=None, help=help_)
    p.add_argument("--fast", action="store_true", help="tiny preset for tests and smoke runs (< 1 min)")
    p.add_argument("--no-record", action="store_true", help="do not write DIR/sweep.mcap")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier sweep in DIR")
    p.add_argument("--resume", metavar="DIR", default=None,
                   help="continue an interrupted sweep (e.g. stopped by a full disk) in DIR from "
                   "its recording: its configuration and completed points are kept; only "
                   "--address and --workers may be given with it")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_sweep)

    t = sub.add_parser(
        "train-expert",
        help="train an SB3 expert on LunarLander-v3 with the RL Zoo's hyperparameters",
        description="Train a stable-baselines3 DQN (or PPO) expert with the RL Zoo's "
        "LunarLander hyperparameters and save the model zip. DQN: 100k steps, about 9 "
        "minutes on 2 CPU cores.",
    )
    t.add_argument("--algo", choices=("dqn", "ppo"), default="dqn", help="algorithm (default dqn)")
    t.add_argument("--out", default="experts/dqn.zip", help="where to save the zip (default experts/dqn.zip)")
    t.add_argument("--timesteps", type=int, default=None, help="training steps (default: the Zoo's: dqn 1e5, ppo 1e6)")
    t.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    t.add_argument("--n-eval", type=int, default=100, help="evaluation episodes after training (default 100)")
    t.add_argument("--overwrite", action="store_true", help="replace an existing zip")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=_train_expert)
