"""How well each per-partition score separates modified from clean partitions (AUC).

    python -m harness.sweep.separability [--seeds 20,...] [--sigmas 0.54,0.81] [--locality partition]
                                   [--out FILE.json]

For every seed: the sweep's clean pool (300 heuristic demonstrations) and trusted set T_C,
the reward-gradient attack at each sigma (whole-trajectory or localized), and per partition
of every demonstration the scores a learner can compute without the ground truth:

- ``o``: Algorithm 1's occupancy distance as implemented (action disagreement with
  pi_C within the state cells the partition visits: blind to a shift of the states);
- ``v``: a true occupancy-measure distance, total variation between the partition's
  state-action visitation and T_C,i's on the same cells;
- ``f``: the average Fréchet distance;
- ``d``: the disagreement with the first reference policy of :mod:`components.repair`.

Prints, per sigma, the AUC of each score (clean vs modified partitions, pooled over the
seeds, and the range over seeds); the ground truth is used for the AUC only.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from components.detection import auc
from components.experts import load_actor_expert
from components.referee import partition_modified
from components.repair import repair_decisions
from components.scoring import PartitionScorer, unscored_decisions
from harness.distributed.actors import clean_pool, fitted_attack, trusted_set
from harness.seeds import CONFIRMATION_SEEDS, check_seeds
from harness.sweep.config import SweepConfig
from recordings import write_atomic

__all__ = ["SCORES", "main", "separability"]

SCORES = ("o", "v", "f", "d")


def _seed_scores(seed: int, sigmas, locality: str, cfg: SweepConfig) -> dict[float, dict]:
    """Every score of every partition at each sigma, and the ground truth, for ``seed``:
    the pool, T_C and attack built as the sweep's actors build them."""
    acfg = cfg.actor_config()
    lcfg = acfg.learner
    n = lcfg.n_partitions
    expert = load_actor_expert(acfg.expert, acfg.trusted_dataset)
    pool, model, scale = clean_pool(expert, seed, acfg)
    attack = fitted_attack(acfg.attack, expert, model, scale, acfg)
    scorer = PartitionScorer(trusted_set(expert, seed, acfg.n_trusted), lcfg)
    out = {}
    for sigma in sigmas:
        demos, mods = attack.apply(
            pool, sigma, np.random.default_rng([seed, round(sigma * 100), 7])
        )
        o, f = scorer.score(demos)
        _, trace = repair_decisions(demos, scorer, lcfg, seed=seed)
        truth = partition_modified(unscored_decisions(demos, lcfg), mods).reshape(len(demos), n)
        out[sigma] = {
            "truth": truth,
            "o": o,
            "v": scorer.visitation(demos),
            "f": f,
            "d": trace.scores[0],
        }
    return out


def separability(seeds, sigmas, locality: str, progress: bool = True) -> dict:
    """Per sigma and score: the pooled AUC and the per-seed AUCs."""
    cfg = SweepConfig(locality=locality)
    per: dict[float, dict[str, list]] = {s: {k: [] for k in SCORES} for s in sigmas}
    pooled: dict[float, dict[str, list]] = {s: {k: [] for k in (*SCORES, "truth")} for s in sigmas}
    for seed in seeds:
        if progress:
            print(f"seed {seed}", file=sys.stderr, flush=True)
        for sigma, sc in _seed_scores(int(seed), sigmas, locality, cfg).items():
            t = sc["truth"].reshape(-1)
            pooled[sigma]["truth"].append(t)
            for k in SCORES:
                x = sc[k].reshape(-1)
                pooled[sigma][k].append(x)
                per[sigma][k].append(auc(x[~t], x[t]))
    rows = []
    for sigma in sigmas:
        t = np.concatenate(pooled[sigma]["truth"])
        for k in SCORES:
            x = np.concatenate(pooled[sigma][k])
            seeds_auc = per[sigma][k]
            rows.append(
                {
                    "sigma": sigma,
                    "score": k,
                    "auc": auc(x[~t], x[t]),
                    "auc_min_seed": float(np.nanmin(seeds_auc)),
                    "auc_max_seed": float(np.nanmax(seeds_auc)),
                    "modified": int(t.sum()),
                    "clean": int((~t).sum()),
                }
            )
    return {"seeds": [int(s) for s in seeds], "locality": locality, "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m harness.sweep.separability",
        description="AUC of every per-partition score (o, a true occupancy distance v, f, "
        "repair's disagreement d) under the reward-gradient attack.",
    )
    conf = ",".join(str(s) for s in CONFIRMATION_SEEDS["sweep"])
    ap.add_argument("--seeds", default=conf, help=f"sweep seeds (default {conf})")
    ap.add_argument("--sigmas", default="0.54,0.81", help="attack strengths (default 0.54,0.81)")
    ap.add_argument(
        "--locality", default="partition", choices=("trajectory", "partition"), help="attack form"
    )
    ap.add_argument("--out", default="", help="also write the rows as JSON to this file")
    a = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",") if s]
        check_seeds(seeds)
        sigmas = [float(s) for s in a.sigmas.split(",") if s]
        if not sigmas or any(not 0 < s <= 1 for s in sigmas):
            raise ValueError(f"sigmas must be in (0, 1], got {a.sigmas!r}")
        if a.out and not Path(a.out).resolve().parent.is_dir():
            raise ValueError(f"--out {a.out!r}: its directory does not exist")
    except ValueError as exc:
        print(f"python -m harness.sweep.separability: error: {exc}", file=sys.stderr)
        return 2
    doc = separability(seeds, sigmas, a.locality)
    print(f"| sigma | score | AUC (pooled) | AUC range over {len(seeds)} seeds |")
    print("|---|---|---|---|")
    for r in doc["rows"]:
        print(
            f"| {r['sigma']:g} | {r['score']} | {r['auc']:.3f} | "
            f"{r['auc_min_seed']:.3f}-{r['auc_max_seed']:.3f} |"
        )
    if a.out:
        write_atomic(a.out, json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
