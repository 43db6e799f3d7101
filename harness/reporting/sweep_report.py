"""The sweep's report: Table 1 beside the paper's numbers, the intervals over seeds, cost vs damage
and the Figure-3-style plots (``report.md`` and PNGs of ``lfd-arena sweep``)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from components.evaluation import seed_interval
from components.types import EvalStats
from harness.reporting.attacks import attack_lines, paired_lines, plot_reward_vs_budget
from harness.reporting.formatting import fmt as _fmt
from harness.reporting.formatting import interval as _interval
from harness.reporting.plots import pyplot, save_png
from harness.reporting.provenance import platform_line
from harness.sweep.paper import PAPER_TABLE1
from harness.sweep.records import PointResult
from harness.sweep.results import SweepResults
from recordings import write_atomic

__all__ = ["aggregate", "write_sweep_report"]


def aggregate(ordered: Sequence[PointResult]) -> dict[tuple[str, str, float], EvalStats]:
    """(attack, learner, sigma) -> statistics over the episodes of all seeds pooled."""
    buckets: dict[tuple[str, str, float], list] = defaultdict(list)
    for r in ordered:
        for res in r.results:
            buckets[(r.key.attack, res.learner, r.key.sigma)].append(res.stats)
    out = {}
    for key, stats in buckets.items():
        out[key] = EvalStats.from_returns(
            np.concatenate([s.returns for s in stats]),
            np.concatenate([s.seeds for s in stats]),
            np.concatenate([s.lengths for s in stats]),
        )
    return out


def write_sweep_report(out: Path, doc: SweepResults, ordered: Sequence[PointResult]) -> None:
    """``report.md`` and its plots of the sweep ``doc``, whose points are ``ordered``."""
    cfg = doc.config
    agg = aggregate(ordered)
    main_attack = cfg.attack
    sigmas = sorted({r.key.sigma for r in ordered})
    learners = list(cfg.learners)
    lines = [
        "# lfd-arena sweep",
        "",
        f"Expert `{cfg.expert}`, attack `{main_attack}` (flip fraction {cfg.flip_frac}, "
        f"locality `{cfg.locality}`), "
        f"{cfg.n_trajectories} demonstrations per point, {cfg.n_eval} evaluation episodes "
        f"per point and seed (each seed its own), seeds {list(cfg.seeds)}. Table 1 pools the "
        "episodes of all seeds, as the paper's does (CI: the 95% bootstrap interval of the "
        "mean of the pooled episodes); the comparisons below are over seeds. Wall time "
        f"{doc.wall_seconds} s. {platform_line(dict(doc.platform))}",
        "",
        "## Table 1 — no defence (ours | paper)",
        "",
        "| sigma_adv | average | std | median | max | min | 95% CI | paper average | paper std | paper median | paper max | paper min |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in sigmas:
        st = agg.get((main_attack, "no-defence", s))
        if st is None:
            continue
        paper = PAPER_TABLE1.get(s)
        p = [_fmt(v) for v in paper] if paper else ["—"] * 5
        label = "Clean" if s == 0 else f"{s:g}"
        lines.append(
            f"| {label} | {_fmt(st.mean)} | {_fmt(st.std)} | {_fmt(st.median)} | {_fmt(st.max)} | "
            f"{_fmt(st.min)} | [{_fmt(st.ci95[0])}, {_fmt(st.ci95[1])}] | " + " | ".join(p) + " |"
        )
    lines += _over_seeds(doc, main_attack, learners, sigmas)
    if doc.detection:
        lines += [
            "",
            "## Detection and partition repair (ground truth by the sweep)",
            "",
            "A partition is modified when it holds at least one altered step. Precision and "
            "recall are those of *rejecting* modified partitions; repair is the fraction of "
            "the clean partitions of modified demonstrations that are kept. Counts of all "
            "seeds summed.",
            "",
            "| attack | sigma_adv | learner | precision | recall | repair | modified partitions | clean partitions | clean of modified demos | rejected |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for row in doc.detection:
            d = row.detection
            lines.append(
                f"| {row.attack} | {row.sigma:g} | {row.learner} | "
                f"{d.precision:.3f} | {d.recall:.3f} | {d.repair:.3f} | "
                f"{d.modified} | {d.clean} | {d.clean_of_modified} | {d.rejected} |"
            )
    lines += _cost_damage(agg, ordered, sigmas)
    per_seed: dict[tuple[str, str, float], list[float]] = defaultdict(list)
    for r in ordered:
        for res in r.results:
            per_seed[(r.key.attack, res.learner, r.key.sigma)].append(float(res.stats.mean))
    png = _plot(out, agg, main_attack, learners, sigmas, per_seed)
    lines += ["", "## Reward vs sigma", "", f"![reward vs sigma]({png})", ""]
    lines += attack_lines(doc, learners)
    budget = plot_reward_vs_budget(out, doc, learners)
    if budget:
        lines += ["", f"![reward vs budget, per attack]({budget})", ""]
    write_atomic(out / "report.md", "\n".join(lines) + "\n")


def _over_seeds(
    doc: SweepResults, attack: str, learners: list[str], sigmas: list[float]
) -> list[str]:
    """The learner variants and their paired differences, over seeds (a seed is one
    replicate)."""
    over = {(r.sigma, r.learner): r for r in doc.over_seeds if r.attack == attack}
    if not over:
        return []
    n = max(len(r.seeds) for r in over.values())
    lines = [
        "",
        "## Learner variants over seeds",
        "",
        f"Mean of the {n} seed means with the 95% t-interval over seeds (a seed is one "
        "replicate: its own pool, trusted set, learner and evaluation episodes), IQM of the "
        "seed means in parentheses.",
        "",
        "| sigma_adv | " + " | ".join(learners) + " |",
        "|---|" + "---|" * len(learners),
    ]
    for s in sigmas:
        cells = []
        for name in learners:
            r = over.get((s, name))
            cells.append("—" if r is None else f"{_interval(r)} ({_fmt(r.iqm)})")
        lines.append(f"| {s:g} | " + " | ".join(cells) + " |")
    paired = [r for r in doc.paired if r.attack == attack]
    lines += paired_lines(
        paired,
        sigmas,
        "## Paired differences over seeds",
        "Mean of the seed-by-seed differences with their 95% t-interval.",
    )
    return lines


def _cost_damage(
    agg: dict[tuple[str, str, float], EvalStats],
    ordered: Sequence[PointResult],
    sigmas: list[float],
) -> list[str]:
    costs: dict[tuple[str, float], list[float]] = defaultdict(list)
    for r in ordered:
        costs[(r.key.attack, r.key.sigma)].append(r.cost_per_demo)
    attacks = sorted({r.key.attack for r in ordered if r.key.sigma > 0})
    clean = {a: agg.get((a, "no-defence", 0.0)) for a in attacks}
    base = next((c for c in clean.values() if c is not None), None)
    if base is None:
        return []
    lines = [
        "",
        "## Cost vs damage of the modification strategies (no defence)",
        "",
        "Cost per demonstration = total modification cost of the batch / number of "
        "demonstrations (cost units: see `components/attacks.py`). Damage = clean mean "
        "reward − attacked mean reward. Damage per cost = damage / cost per demonstration.",
        "",
        "| attack | sigma_adv | mean reward | cost per demo | damage | damage per cost |",
        "|---|---|---|---|---|---|",
    ]
    for a in attacks:
        for s in sigmas:
            st = agg.get((a, "no-defence", s))
            if st is None or s == 0:
                continue
            c = float(np.mean(costs[(a, s)]))
            dmg = base.mean - st.mean
            ratio = dmg / c if c > 0 else float("nan")
            lines.append(f"| {a} | {s:g} | {_fmt(st.mean)} | {c:.2f} | {_fmt(dmg)} | {ratio:.2f} |")
    return lines


def _plot(
    out: Path,
    agg,
    attack: str,
    learners: list[str],
    sigmas: list[float],
    per_seed: dict[tuple[str, str, float], list[float]],
) -> str:
    """Reward vs sigma per learner variant: bars, the 95% bootstrap interval of the pooled
    episodes; bands, the 95% t-interval over the seeds' means (a seed is one replicate)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for name in learners:
        xs, ys, lo, hi, band = [], [], [], [], []
        for s in sigmas:
            st = agg.get((attack, name, s))
            if st is None:
                continue
            xs.append(s)
            ys.append(st.mean)
            lo.append(st.mean - st.ci95[0])
            hi.append(st.ci95[1] - st.mean)
            band.append(seed_interval(per_seed.get((attack, name, s), [])))
        bars = ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=name)
        b = np.asarray(band, float).reshape(-1, 2)
        if len(b) and np.isfinite(b).any():
            ax.fill_between(xs, b[:, 0], b[:, 1], color=bars.lines[0].get_color(), alpha=0.12, lw=0)
    ps = [s for s in sigmas if s in PAPER_TABLE1]
    ax.plot(ps, [PAPER_TABLE1[s][0] for s in ps], "k--", alpha=0.5, label="paper Table 1")
    ax.axhline(200, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("adversarial strength sigma_adv")
    ax.set_ylabel("mean evaluation reward")
    ax.set_title(f"LunarLander-v3, attack {attack} (bands: 95% over seeds)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    name = "reward_vs_sigma.png"
    save_png(fig, out / name)
    plt.close(fig)
    return name
