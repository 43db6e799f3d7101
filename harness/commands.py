"""Subcommands of ``lfd-arena`` owned by the harness (sweep, train-expert, ...)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the harness's subcommands to the top-level parser."""
