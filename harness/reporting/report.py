"""Reports: Table 1 beside the paper's numbers, Figure-3-style plots, cost vs damage."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from components.evaluation import seed_interval
from components.strategies import fixed_attack_of, fixed_sigma_of
from components.types import EvalStats
from harness.reporting.attacks import attack_lines, paired_lines, plot_reward_vs_budget
from harness.reporting.formatting import fmt as _fmt
from harness.reporting.formatting import interval as _interval
from harness.reporting.game import game_lines, probe_lines
from harness.reporting.provenance import platform_line
from harness.sweep.paper import PAPER_TABLE1
from recordings import write_atomic

__all__ = ["aggregate", "write_sweep_report", "write_tournament_report"]


def aggregate(ordered: list[dict]) -> dict[tuple[str, str, float], EvalStats]:
    """(attack, learner, sigma) -> statistics over the episodes of all seeds pooled."""
    buckets: dict[tuple[str, str, float], list] = defaultdict(list)
    for r in ordered:
        for res in r["results"]:
            buckets[(r["attack"], res["learner"], r["sigma"])].append(res["stats"])
    out = {}
    for key, stats in buckets.items():
        out[key] = EvalStats.from_returns(
            np.concatenate([s.returns for s in stats]),
            np.concatenate([s.seeds for s in stats]),
            np.concatenate([s.lengths for s in stats]),
        )
    return out


def _pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (imported on first use: it is heavy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    """A figure as PNG, written atomically (never a half-written file, also on a full disk)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    write_atomic(path, buf.getvalue())


def write_sweep_report(out: Path, doc: dict, ordered: list[dict]) -> None:
    cfg = doc["config"]
    agg = aggregate(ordered)
    main_attack = cfg["attack"]
    sigmas = sorted({r["sigma"] for r in ordered})
    learners = list(cfg["learners"])
    seeds = cfg["seeds"]
    lines = [
        "# lfd-arena sweep",
        "",
        f"Expert `{cfg['expert']}`, attack `{main_attack}` (flip fraction {cfg['flip_frac']}, "
        f"locality `{cfg.get('locality', 'trajectory')}`), "
        f"{cfg['n_trajectories']} demonstrations per point, {cfg['n_eval']} evaluation episodes "
        f"per point and seed (each seed its own), seeds {list(seeds)}. Table 1 pools the "
        "episodes of all seeds, as the paper's does (CI: the 95% bootstrap interval of the "
        "mean of the pooled episodes); the comparisons below are over seeds. Wall time "
        f"{doc.get('wall_seconds', float('nan'))} s. {platform_line(doc.get('platform'))}",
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
    det = doc.get("detection")
    if det:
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
        for row in det:
            lines.append(
                f"| {row['attack']} | {row['sigma']:g} | {row['learner']} | "
                f"{row['precision']:.3f} | {row['recall']:.3f} | {row['repair']:.3f} | "
                f"{row['modified']} | {row['clean']} | {row['clean_of_modified']} | "
                f"{row['rejected']} |"
            )
    lines += _cost_damage(agg, ordered, sigmas)
    per_seed: dict[tuple[str, str, float], list[float]] = defaultdict(list)
    for r in ordered:
        for res in r["results"]:
            per_seed[(r["attack"], res["learner"], r["sigma"])].append(float(res["stats"].mean))
    png = _plot(out, agg, main_attack, learners, sigmas, per_seed)
    lines += ["", "## Reward vs sigma", "", f"![reward vs sigma]({png})", ""]
    lines += attack_lines(doc, learners)
    budget = plot_reward_vs_budget(out, doc, learners)
    if budget:
        lines += ["", f"![reward vs budget, per attack]({budget})", ""]
    write_atomic(out / "report.md", "\n".join(lines) + "\n")


def _over_seeds(doc: dict, attack: str, learners: list[str], sigmas: list[float]) -> list[str]:
    """The learner variants and their paired differences, over seeds (a seed is one
    replicate)."""
    over = {
        (r["sigma"], r["learner"]): r for r in doc.get("over_seeds", []) if r["attack"] == attack
    }
    if not over:
        return []
    n = max(len(r["seeds"]) for r in over.values())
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
            cells.append("—" if r is None else f"{_interval(r)} ({_fmt(r['iqm'])})")
        lines.append(f"| {s:g} | " + " | ".join(cells) + " |")
    paired = [r for r in doc.get("paired", []) if r["attack"] == attack]
    lines += paired_lines(
        paired,
        sigmas,
        "## Paired differences over seeds",
        "Mean of the seed-by-seed differences with their 95% t-interval.",
    )
    return lines


def _cost_damage(agg, ordered, sigmas) -> list[str]:
    costs: dict[tuple[str, float], list[float]] = defaultdict(list)
    for r in ordered:
        costs[(r["attack"], r["sigma"])].append(r["cost_per_demo"])
    attacks = sorted({r["attack"] for r in ordered if r["sigma"] > 0})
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
    plt = _pyplot()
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
    _save(fig, out / name)
    plt.close(fig)
    return name


def _heatmap(out: Path, name: str, matrix, rows, cols, title: str, fmt: str) -> str:
    plt = _pyplot()
    m = np.asarray(matrix, float)
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(cols), 1.2 + 0.7 * len(rows)), dpi=110)
    im = ax.imshow(m, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(cols)), cols, rotation=30, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel("expert strategy")
    ax.set_ylabel("learner strategy")
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            ax.text(j, i, format(m[i, j], fmt), ha="center", va="center", color="w", fontsize=8)
    fig.colorbar(im, ax=ax)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    _save(fig, out / name)
    plt.close(fig)
    return name


def _rounds_plot(out: Path, results: dict) -> str:
    """Learning curves per learner strategy (bands: seed-level 95% intervals) and the
    experts' sigma by round (bands: the spread over matches); integer round ticks."""
    plt = _pyplot()
    from matplotlib.ticker import MaxNLocator  # with pyplot: heavy, imported when plotting

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    for name, c in results.get("curves", {}).items():
        x = np.arange(len(c["mean"]))
        style = "--" if "reference" in name else "-"
        (line,) = axes[0].plot(x, c["mean"], style, marker="o", ms=3, label=name)
        lo, hi = np.asarray(c["lo"], float), np.asarray(c["hi"], float)
        if np.isfinite(lo).any():
            axes[0].fill_between(x, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
    trusted = results.get("references", {}).get("trusted_only", {})
    if np.isfinite(trusted.get("mean", np.nan)):
        axes[0].axhline(trusted["mean"], color="grey", ls=":", label="trusted-only (final)")
    for expert in results["expert_strategies"]:
        ms = [m for m in results["matches"] if m["expert"] == expert and not m.get("reference")]
        s = np.array([[h["sigma"] for h in m["rounds"]] for m in ms])
        x = np.arange(s.shape[1])
        (line,) = axes[1].plot(x, s.mean(axis=0), marker="o", ms=3, label=expert)
        axes[1].fill_between(
            x, s.min(axis=0), s.max(axis=0), color=line.get_color(), alpha=0.12, lw=0
        )
    axes[0].set(
        xlabel="round",
        ylabel="mean reward (20-episode evaluations)",
        title="learner reward by round (band: 95% over seeds)",
    )
    axes[1].set(xlabel="round", ylabel="sigma_adv", title="expert's sigma by round (band: min-max)")
    for ax in axes:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out / "rounds.png")
    plt.close(fig)
    return "rounds.png"


def _figure3_plot(out: Path, results: dict) -> str | None:
    """Final reward against the fixed experts' sigma (a ``fixed:SIGMA`` expert per point),
    per learner strategy, beside trusted-only: Figure 3 through the game."""
    sig = {e: fixed_sigma_of(e) for e in results["expert_strategies"]}
    sig = {e: v for e, v in sig.items() if v is not None and fixed_attack_of(e) is None}
    if len(set(sig.values())) < len(sig) or len(sig) < 2:
        return None
    plt = _pyplot()
    order = sorted(sig, key=sig.__getitem__)
    x = np.array([sig[e] for e in order])
    fig, ax = plt.subplots(figsize=(6.5, 4), dpi=110)
    for row in results["leaderboard"]:
        m = np.array([row["against"][e]["mean"] for e in order])
        lo = np.array([row["against"][e]["ci95"][0] for e in order])
        hi = np.array([row["against"][e]["ci95"][1] for e in order])
        (line,) = ax.plot(x, m, marker="o", label=row["learner"])
        if np.isfinite(lo).any():
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
    t = results.get("references", {}).get("trusted_only", {})
    if np.isfinite(t.get("mean", np.nan)):
        ax.axhline(t["mean"], color="grey", ls=":", label="trusted-only")
        lo, hi = t["ci95"]
        if np.isfinite(lo):
            ax.axhspan(lo, hi, color="grey", alpha=0.1, lw=0)
    ax.set(
        xlabel="sigma_adv (fixed expert)",
        ylabel="final reward",
        title="Figure 3 through the game (band: 95% over seeds)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out / "figure3.png")
    plt.close(fig)
    return "figure3.png"


def _fmt_stat(st: dict) -> str:
    lo, hi = st.get("ci95", [float("nan")] * 2)
    return f"{st['mean']:.1f} [{lo:.1f}, {hi:.1f}]"


def write_tournament_report(out: Path, results: dict) -> None:
    cfg = results["config"]
    es, ls = results["expert_strategies"], results["learner_strategies"]
    n_played = sum(1 for m in results["matches"] if not m.get("reference"))
    n_seeds = len(cfg["seeds"])
    lines = [
        "# lfd-arena tournament",
        "",
        f"{n_played} matches ({len(ls)} learner x {len(es)} expert strategies x "
        f"{n_seeds} seeds) plus {len(results['matches']) - n_played} reference matches, "
        f"{cfg['rounds']} rounds each, {cfg['n_demos']} demonstrations per round"
        + (f" and {cfg['dagger']} DAgger rollouts" if cfg.get("dagger") else "")
        + f", {cfg['n_eval']} evaluation episodes per round and {cfg.get('n_final_eval', '?')} "
        f"in the final evaluation of every match's last policy, attack `{cfg['attack']}`, "
        f"expert `{cfg['expert']}`, learner memory `{cfg.get('memory', 'aggregate')}`. Wall time "
        f"{results.get('wall_seconds', float('nan'))} s on {results.get('cluster_cpus', '?')} CPUs "
        f"({results.get('rounds_per_minute', '?')} rounds/min)"
        + (
            f"; a resumed run: {results['resumed_rounds']} of its rounds came from the "
            "interrupted run's recording, so the wall time covers only the rest."
            if results.get("resumed_rounds")
            else "."
        )
        + (f" {platform_line(results.get('platform'))}" if results.get("platform") else ""),
        "",
        f"Intervals are 95% t-intervals over the {n_seeds} seeds (a seed is one replicate: its own "
        "pool, trusted set and final-evaluation episodes); per seed, a strategy's value is the "
        "mean over its matches. Differences with trusted-only are paired by seed.",
        "",
        "## References (final evaluation, per seed)",
        "",
        "| reference | final reward | 95% CI over seeds | per seed |",
        "|---|---|---|---|",
    ]
    for key, name in (
        ("trusted_only", "trusted-only (T_C alone)"),
        ("clean", "clean learner (sigma 0 against accept-all, same size)"),
    ):
        st = results.get("references", {}).get(key)
        if st and st.get("per_seed"):
            lo, hi = st["ci95"]
            per = ", ".join(f"{v:.1f}" for v in st["per_seed"].values())
            lines.append(f"| {name} | {st['mean']:.1f} | [{lo:.1f}, {hi:.1f}] | {per} |")
    lines += [
        "",
        "## Leaderboard of learner strategies (final reward of the last policy)",
        "",
        "| rank | learner | final reward [95% CI] | minus trusted-only [95% CI] | worst case (expert) "
        "| mean reward over rounds | learner win rate | matches |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, row in enumerate(results["leaderboard"], 1):
        d = row.get("minus_trusted_only")
        lines.append(
            f"| {k} | {row['learner']} | {_fmt_stat(row['final_reward'])} | "
            f"{_fmt_stat(d) if d else '-'} | {row['worst_final_reward']:.1f} ({row['worst_expert']}) | "
            f"{row['mean_reward']:.1f} | {row['learner_win_rate']:.2f} | {row['matches']} |"
        )
    lines += [
        "",
        "## Final reward against each expert strategy (mean [95% CI over seeds]; "
        "below: minus trusted-only, paired by seed)",
        "",
        "| learner \\ expert | " + " | ".join(es) + " |",
        "|---|" + "---|" * len(es),
    ]
    for row in results["leaderboard"]:
        lines.append(
            f"| {row['learner']} | " + " | ".join(_fmt_stat(row["against"][e]) for e in es) + " |"
        )
        if all("minus_trusted_only" in row["against"][e] for e in es):
            lines.append(
                "| minus trusted-only | "
                + " | ".join(_fmt_stat(row["against"][e]["minus_trusted_only"]) for e in es)
                + " |"
            )
    for title, key, fmt in (
        ("Expert win rate (rows: learner, columns: expert)", "expert_win_rate_matrix", ".2f"),
        (
            "Mean reward over the rounds (rows: learner, columns: expert)",
            "round_payoff_matrix",
            ".1f",
        ),
    ):
        lines += [
            "",
            f"## {title}",
            "",
            "| learner \\ expert | " + " | ".join(es) + " |",
            "|---|" + "---|" * len(es),
        ]
        for i, learner in enumerate(ls):
            lines.append(
                f"| {learner} | " + " | ".join(format(v, fmt) for v in results[key][i]) + " |"
            )
    nash = results["nash"]
    lines += [
        "",
        "## Nash equilibrium of the empirical meta-game (zero-sum on the learner's final reward)",
        "",
        f"Game value: {nash['value']:.1f} (exploitability of the solution {nash['exploitability']:.2g}).",
        "",
        "| side | strategy | probability |"
        + (" in support (bootstrap) |" if nash.get("bootstrap") else ""),
        "|---|---|---|" + ("---|" if nash.get("bootstrap") else ""),
    ]
    boot = nash.get("bootstrap")
    for side in ("learner", "expert"):
        for name, p in nash[side].items():
            inside = f" | {boot[side + '_in_support'][name]:.0%}" if boot else ""
            lines.append(f"| {side} | {name} | {p:.3f}{inside} |")
    if boot:
        lo, hi = boot["value_ci95"]
        lines += [
            "",
            f"Bootstrap over the {len(boot['seeds'])} seeds ({boot['resamples']} resamples of "
            "the seeds, each solved on its mean payoff matrix; the last column above is how "
            "often a strategy is in the equilibrium's support): the support equals that of "
            f"all seeds in {boot['support_stable']:.0%} of the resamples; the value's 95% "
            f"interval is [{lo:.1f}, {hi:.1f}].",
        ]
    lines += [
        "",
        "## Learning curves (mean reward per round; 95% interval over seeds)",
        "",
        "| curve | " + " | ".join(f"r{r}" for r in range(cfg["rounds"])) + " |",
        "|---|" + "---|" * cfg["rounds"],
    ]
    for name, c in results.get("curves", {}).items():
        lines.append(f"| {name} | " + " | ".join(f"{v:.1f}" for v in c["mean"]) + " |")
    lines += probe_lines(results)
    lines += game_lines(results)
    wr = _heatmap(
        out, "win_rate.png", results["expert_win_rate_matrix"], ls, es, "expert win rate", ".2f"
    )
    pm = _heatmap(
        out, "payoff.png", results["payoff_matrix"], ls, es, "learner final reward", ".0f"
    )
    rp = _rounds_plot(out, results)
    f3 = _figure3_plot(out, results)
    lines += [
        "",
        "## Plots",
        "",
        f"![win rate]({wr})",
        "",
        f"![payoff]({pm})",
        "",
        f"![rounds]({rp})",
        "",
    ]
    if f3:
        lines += [f"![figure 3 through the game]({f3})", ""]
    write_atomic(out / "report.md", "\n".join(lines) + "\n")
