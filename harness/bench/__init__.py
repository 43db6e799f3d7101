"""``lfd-arena bench``: the project's performance targets, each measured against a baseline.

Every row is a ratio ``measured / baseline`` of two figures measured in the same run, in
this process (or in the worker processes it starts), side by side; no figure is typed by
hand. The targets are the project's; ``met`` says whether this run reached them.

====  ==================  ===============================================================
row   name                measured vs baseline
====  ==================  ===============================================================
1     frechet             our batched Fréchet kernel vs ``similaritymeasures.frechet_dist``
2     scorer              ``PartitionScorer.score`` on all threads vs on one thread
3     policy-eval         a learned chained policy acting vs raw random-action stepping
4     generation          heuristic-expert trajectory generation vs raw stepping
5     tournament-cpus     tournament rounds/min on a 2-CPU vs a 1-CPU local Ray instance
6     recording           the same tournament with the MCAP recording on vs off
7     memory              peak RSS of driver + Ray processes vs the idle Ray instance
8     sweep               the paper-scale sweep (estimated from a smaller one, or run)
9     defended-fit        one defended fit at paper scale vs ``train_bc`` on the same data
scal  scaling             cost of ``score()`` vs #demonstrations and vs partition length
====  ==================  ===============================================================

Usage::

    lfd-arena bench --fast --out /tmp/bf         # CI smoke run, a few minutes
    lfd-arena bench --out .                      # default mode: BENCHMARKS.md, benchmarks.json
    lfd-arena bench --only 1,3,4 --out /tmp/b    # selected rows

From Python: :func:`harness.bench.run.run_bench`. On a shared machine the timings move with the other
load; the load average is recorded before and after every row.
"""

from harness.bench.render import console_table, markdown
from harness.bench.rows import ROWS, Check, make_row, parse_rows
from harness.bench.sizes import Sizes

__all__ = ["ROWS", "Check", "Sizes", "console_table", "make_row", "markdown", "parse_rows"]
