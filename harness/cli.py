"""The ``lfd-arena`` command.

Usage examples::

    lfd-arena sweep --fast --out out/sweep          # Table 1 in about a minute
    lfd-arena sweep --out out/sweep                 # default scale
    lfd-arena train-expert --algo dqn --out experts/dqn.zip
    lfd-arena audit out/sweep/sweep.mcap

Every user mistake (a value out of range, a missing or corrupt file) ends in one line
``lfd-arena: error: ...`` and exit code 2. A full disk (a fault of the machine, not of the
input) ends in one line too, saying what is kept and how to go on, and exit code 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _build_parser() -> argparse.ArgumentParser:
    from harness import commands

    parser = argparse.ArgumentParser(
        prog="lfd-arena",
        description="Learn robustly from adversarial expert demonstrations on LunarLander: "
        "attacks, defences, games, tournaments, recordings.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    commands.register(sub)
    try:
        from recordings import cli as rec_cli
    except ImportError:  # pragma: no cover - recordings not installed
        rec_cli = None
    if rec_cli is not None:
        rec_cli.register(sub)
    try:
        from harness import bench
    except ImportError:  # pragma: no cover - bench module absent
        bench = None
    if bench is not None and hasattr(bench, "register"):
        bench.register(sub)
    return parser


LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray reads this when it is imported: ``0`` makes a local instance use 127.0.0.1 as its
node address, so that its servers (GCS, raylet, object manager, workers) listen on the
loopback interface only. Without it Ray advertises, and listens on, every interface."""


def loopback_only() -> bool:
    """Make a local Ray instance started by this process listen on 127.0.0.1 only.

    Must run before ``ray`` is imported; does nothing (and returns False) when it already
    is, when the user set the variable, or when the run joins a cluster (``RAY_ADDRESS``),
    whose nodes must reach this driver over the network."""
    import os

    if "ray" in sys.modules or LOOPBACK_ENV in os.environ or os.environ.get("RAY_ADDRESS"):
        return False
    os.environ[LOOPBACK_ENV] = "0"
    return True


def main(argv: Sequence[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    address = getattr(args, "address", None)
    if not address and getattr(args, "config", None):  # an address in the TOML file
        try:
            from harness.config import load_toml

            address = load_toml(args.config).get("address")
        except ValueError:
            pass  # reported when the config is read for real
    if not address:
        loopback_only()
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("lfd-arena: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        from harness.outputs import disk_full, out_of_space

        full = disk_full(exc)
        if full is not None:
            print(f"lfd-arena: error: {out_of_space(full, 'nothing more was written')}",
                  file=sys.stderr)
            return 1
        # an error raised inside a Ray task arrives wrapped: report the original one
        cause = getattr(exc, "cause", None)
        if isinstance(cause, ValueError | OSError):
            exc = cause
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"lfd-arena: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
