"""How well each per-partition score separates modified from clean partitions (AUC).

    python -m harness.separability [--seeds 20,...] [--sigmas 0.54,0.81] [--locality partition]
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

from components.attacks import CostScale, make_attack
from components.detection import auc
from components.experts import generate_trajectories, load_expert
from components.referee import partition_modified
from components.repair import disagreement, reference_policy
from components.reward_grad import RewardModel
from components.scoring import PartitionScorer, unscored_decisions
from harness.seeds import CONFIRMATION_SEEDS, pool_seeds, trusted_seeds
from harness.sweep_config import SweepConfig

__all__ = ["SCORES", "main", "separability"]

SCORES = ("o", "v", "f", "d")


def _seed_scores(seed: int, sigmas, locality: str, cfg: SweepConfig) -> dict[float, dict]:
    acfg = cfg.actor_config()
    lcfg = acfg.learner
    n = lcfg.n_partitions
    expert = load_expert(cfg.expert)
    pool = generate_trajectories(expert, pool_seeds(seed, cfg.n_trajectories))
    trusted = generate_trajectories(
        expert,
        trusted_seeds(seed, cfg.n_trusted),
        ids=[1_000_000 + i for i in range(cfg.n_trusted)],
    )
    attack = make_attack(
        cfg.attack,
        expert=expert,
        scale=CostScale.fit(pool),
        reward_model=RewardModel.fit(pool, seed=seed),
        flip_frac=cfg.flip_frac,
        locality=locality,
        n_partitions=n,
    )
    scorer = PartitionScorer(trusted, lcfg)
    out = {}
    for sigma in sigmas:
        demos, mods = attack.apply(
            pool, sigma, np.random.default_rng([seed, round(sigma * 100), 7])
        )
        o, f = scorer.score(demos)
        v = scorer.visitation(demos)
        passed = o.mean(axis=1) < scorer.clean_demo_threshold()
        ref = reference_policy(demos, np.repeat(passed[:, None], n, axis=1), trusted, lcfg, seed)
        d = disagreement(ref, demos, n)
        truth = partition_modified(unscored_decisions(demos, lcfg), mods).reshape(len(demos), n)
        out[sigma] = {"truth": truth, "o": o, "v": v, "f": f, "d": d}
    return out


def separability(seeds, sigmas, locality: str, progress: bool = True) -> dict:
    """Per sigma and score: the pooled AUC and the per-seed AUCs."""
    cfg = SweepConfig(locality=locality)
    per: dict[float, dict[str, list]] = {s: {k: [] for k in (*SCORES, "pooled")} for s in sigmas}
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
        prog="python -m harness.separability",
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
        sigmas = [float(s) for s in a.sigmas.split(",") if s]
        if not seeds or not sigmas or any(not 0 < s <= 1 for s in sigmas):
            raise ValueError("need seeds and sigmas in (0, 1]")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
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
        Path(a.out).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
