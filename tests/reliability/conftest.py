"""The reliability suite's shared reference: one unfaulted tournament."""

from __future__ import annotations

import pytest

from tests.reliability.faults import fast_config, recorded


@pytest.fixture(scope="session")
def baseline(ray_session, tmp_path_factory):
    """The unfaulted reference run: results and what its recording holds."""
    from harness.tournament.run import run_tournament

    out = tmp_path_factory.mktemp("baseline")
    res = run_tournament(fast_config(), progress=False, out_dir=out)
    return {"results": res, "recorded": recorded(out / "tournament.mcap"), "dir": out}
