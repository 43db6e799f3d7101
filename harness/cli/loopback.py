"""Keeping a local Ray instance started by the command line on the loopback interface."""

from __future__ import annotations

import os
import sys

__all__ = ["LOOPBACK_ENV", "loopback_only"]

LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray reads this when it is imported: ``0`` makes a local instance use 127.0.0.1 as its
node address, so that its servers (GCS, raylet, object manager, workers) listen on the
loopback interface only. Without it Ray advertises, and listens on, every interface."""


def loopback_only(address: str | None = None) -> bool:
    """Make a local Ray instance started by this process listen on 127.0.0.1 only.

    Must run before ``ray`` is imported; does nothing (and returns False) when it already
    is, when the user set the variable, or when the run joins a cluster (``address`` or
    ``RAY_ADDRESS``), whose nodes must reach this driver over the network."""
    if (
        address
        or "ray" in sys.modules
        or LOOPBACK_ENV in os.environ
        or os.environ.get("RAY_ADDRESS")
    ):
        return False
    os.environ[LOOPBACK_ENV] = "0"
    return True
