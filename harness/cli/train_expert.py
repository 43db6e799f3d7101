"""``lfd-arena train-expert``: an SB3 expert for LunarLander-v3 with the RL Zoo's settings."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def run(args: argparse.Namespace) -> int:
    from harness.train_expert import train_expert  # imports torch and stable-baselines3

    path, stats = train_expert(
        algo=args.algo,
        out=args.out,
        timesteps=args.timesteps,
        seed=args.seed,
        n_eval=args.n_eval,
        overwrite=args.overwrite,
        progress=not args.quiet,
    )
    print(
        f"saved {path}; evaluation over {stats.episodes} episodes: mean {stats.mean:.1f} "
        f"(95% CI {stats.ci95[0]:.1f}..{stats.ci95[1]:.1f})"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser(
        "train-expert",
        help="train an SB3 expert on LunarLander-v3 with the RL Zoo's hyperparameters",
        description="Train a stable-baselines3 DQN (or PPO) expert with the RL Zoo's "
        "LunarLander hyperparameters and save the model zip. DQN: 100k steps, about 9 "
        "minutes on 2 CPU cores.",
    )
    t.add_argument("--algo", choices=("dqn", "ppo"), default="dqn", help="algorithm (default dqn)")
    t.add_argument(
        "--out", default="experts/dqn.zip", help="where to save the zip (default experts/dqn.zip)"
    )
    t.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="training steps (default: the Zoo's: dqn 1e5, ppo 1e6)",
    )
    t.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    t.add_argument(
        "--n-eval", type=int, default=100, help="evaluation episodes after training (default 100)"
    )
    t.add_argument("--overwrite", action="store_true", help="replace an existing zip")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=run)
