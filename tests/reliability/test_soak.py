"""Long runs: a soak tournament of 558 rounds (93 short matches of 6 rounds on the slots,
evaluators and recorder of one local Ray instance), its memory sampled every second. After
the warm-up (the first fifth of the rounds) nothing grows by more than 10% up to the last
fifth: the driver, the actors of each class, the whole process tree (peaks of the RSS),
the object store and the driver's store of small objects (their means, which hold only
objects in flight; growth under 0.5 MiB is noise there). The figures are printed
(``pytest -s``); ``python -m harness.bench.soak`` prints the same table.

Runs in a subprocess: the soak starts its own Ray instance, and a test session holds one.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

GROWTH = 0.10
SCRIPT = textwrap.dedent("""
    import json, sys
    from harness.limits import estimate_memory
    from harness.soak import run_soak, soak_config

    cfg = soak_config()
    rep = run_soak(cfg)
    print(json.dumps({"rounds": rep.rounds, "table": rep.table(),
                      "estimate_mib": estimate_memory(cfg, 2).mib,
                      "tree_mib": rep.window["process tree RSS (sum)"][1] / (1 << 20),
                      "grown": {k: rep.grown(k, float(sys.argv[1])) for k in rep.window},
                      "samples": len(rep.samples), "wall": rep.wall_seconds}))
""")


@pytest.mark.slow
def test_soak_memory_stays_flat():
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(GROWTH)],
        capture_output=True,
        text=True,
        timeout=3 * 3600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    print(
        f"\n{res['rounds']} rounds in {res['wall']:.0f} s, {res['samples']} samples\n{res['table']}"
    )
    assert res["rounds"] >= 500
    # the memory estimated before the run (harness.limits) within a factor of 2 of the peak
    assert 0.5 <= res["tree_mib"] / res["estimate_mib"] <= 2.0, res
    names = (
        "driver RSS",
        "actors RSS (sum)",
        "ExpertActor RSS (sum)",
        "LearnerActor RSS (sum)",
        "EvaluatorActor RSS (sum)",
        "Recorder RSS (sum)",
        "process tree RSS (sum)",
        "object store used",
        "driver's in-process object store",
    )
    assert set(names) <= set(res["grown"]), "a quantity was not sampled in both windows"
    grown = [name for name in names if res["grown"][name]]
    assert not grown, f"grew by more than {GROWTH:.0%}: {grown}"
