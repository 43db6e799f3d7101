"""What an evaluator's worker process loads: acting needs neither torch nor numba."""

from __future__ import annotations

import subprocess
import sys


def test_evaluator_process_loads_neither_torch_nor_numba():
    """An evaluator only acts (numpy forward passes of the chained policy): its process must
    not pay torch's ~180 MB of resident memory or numba's start-up. Checked in a fresh
    interpreter, as a Ray worker starts, with the actor's own set-up and one evaluation."""
    code = (
        "import sys\n"
        "from harness.distributed.evaluators import EvaluatorActor\n"
        "from harness.distributed.workers import one_thread\n"
        "one_thread()\n"
        "from components.evaluation import evaluate\n"
        "from components.experts import HeuristicExpert\n"
        "evaluate(HeuristicExpert(), 1)\n"
        "print(sorted(m for m in ('torch', 'numba') if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout + out.stderr
