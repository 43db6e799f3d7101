"""The tournament's report: leaderboard, payoff and win-rate heatmaps, the learning curves and
the game's sections (``report.md`` and PNGs of ``lfd-arena tournament``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from components.strategies import fixed_attack_of, fixed_sigma_of
from harness.reporting.game import game_lines, probe_lines
from harness.reporting.plots import pyplot, save_png
from harness.reporting.provenance import platform_line
from harness.tournament.records import Nash, SeedStat, TournamentResults
from recordings import write_atomic

__all__ = ["write_tournament_report"]


def _heatmap(out: Path, name: str, matrix, rows, cols, title: str, fmt: str) -> str:
    plt = pyplot()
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
    save_png(fig, out / name)
    plt.close(fig)
    return name


def _rounds_plot(out: Path, results: TournamentResults) -> str:
    """Learning curves per learner strategy (bands: seed-level 95% intervals) and the
    experts' sigma by round (bands: the spread over matches); integer round ticks."""
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator  # with pyplot: heavy, imported when plotting

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    for name, c in results.curves.items():
        x = np.arange(len(c.mean))
        style = "--" if "reference" in name else "-"
        (line,) = axes[0].plot(x, c.mean, style, marker="o", ms=3, label=name)
        lo, hi = np.asarray(c.lo, float), np.asarray(c.hi, float)
        if np.isfinite(lo).any():
            axes[0].fill_between(x, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
    trusted = results.references.trusted_only
    if np.isfinite(trusted.mean):
        axes[0].axhline(trusted.mean, color="grey", ls=":", label="trusted-only (final)")
    for expert in results.expert_strategies:
        ms = [m for m in results.matches if m.expert == expert and not m.reference]
        s = np.array([[h.sigma for h in m.rounds] for m in ms])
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
    save_png(fig, out / "rounds.png")
    plt.close(fig)
    return "rounds.png"


def _figure3_plot(out: Path, results: TournamentResults) -> str | None:
    """Final reward against the fixed experts' sigma (a ``fixed:SIGMA`` expert per point),
    per learner strategy, beside trusted-only: Figure 3 through the game."""
    sig = {e: fixed_sigma_of(e) for e in results.expert_strategies}
    sig = {e: v for e, v in sig.items() if v is not None and fixed_attack_of(e) is None}
    if len(set(sig.values())) < len(sig) or len(sig) < 2:
        return None
    plt = pyplot()
    order = sorted(sig, key=sig.__getitem__)
    x = np.array([sig[e] for e in order])
    fig, ax = plt.subplots(figsize=(6.5, 4), dpi=110)
    for row in results.leaderboard:
        m = np.array([row.against[e].mean for e in order])
        lo = np.array([row.against[e].ci95[0] for e in order])
        hi = np.array([row.against[e].ci95[1] for e in order])
        (line,) = ax.plot(x, m, marker="o", label=row.learner)
        if np.isfinite(lo).any():
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
    t = results.references.trusted_only
    if np.isfinite(t.mean):
        ax.axhline(t.mean, color="grey", ls=":", label="trusted-only")
        lo, hi = t.ci95
        if np.isfinite(lo):
            ax.axhspan(lo, hi, color="grey", alpha=0.1, lw=0)
    ax.set(
        xlabel="sigma_adv (fixed expert)",
        ylabel="final reward",
        title="Figure 3 through the game (band: 95% over seeds)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, out / "figure3.png")
    plt.close(fig)
    return "figure3.png"


def _fmt_stat(st: SeedStat) -> str:
    lo, hi = st.ci95
    return f"{st.mean:.1f} [{lo:.1f}, {hi:.1f}]"


def _overview_lines(results: TournamentResults) -> list[str]:
    """The title, what was played, how long it took and how the intervals are made."""
    cfg = results.tournament_config()
    es, ls = results.expert_strategies, results.learner_strategies
    n_played = sum(1 for m in results.matches if not m.reference)
    n_seeds = len(cfg.seeds)
    run = results.run
    return [
        "# lfd-arena tournament",
        "",
        f"{n_played} matches ({len(ls)} learner x {len(es)} expert strategies x "
        f"{n_seeds} seeds) plus {len(results.matches) - n_played} reference matches, "
        f"{cfg.rounds} rounds each, {cfg.n_demos} demonstrations per round"
        + (f" and {cfg.dagger} DAgger rollouts" if cfg.dagger else "")
        + f", {cfg.n_eval} evaluation episodes per round and {cfg.n_final_eval} "
        f"in the final evaluation of every match's last policy, attack `{cfg.attack}`, "
        f"expert `{cfg.expert}`, learner memory `{cfg.memory}`. Wall time "
        f"{run.wall_seconds if run else float('nan')} s on {run.cluster_cpus if run else '?'} "
        f"CPUs ({run.rounds_per_minute if run else '?'} rounds/min)"
        + (
            f"; a resumed run: {run.resumed_rounds} of its rounds came from the "
            "interrupted run's recording, so the wall time covers only the rest."
            if run and run.resumed_rounds
            else "."
        )
        + (f" {platform_line(dict(run.platform))}" if run and run.platform else ""),
        "",
        f"Intervals are 95% t-intervals over the {n_seeds} seeds (a seed is one replicate: its own "
        "pool, trusted set and final-evaluation episodes); per seed, a strategy's value is the "
        "mean over its matches. Differences with trusted-only are paired by seed.",
    ]


def _reference_lines(results: TournamentResults) -> list[str]:
    lines = [
        "",
        "## References (final evaluation, per seed)",
        "",
        "| reference | final reward | 95% CI over seeds | per seed |",
        "|---|---|---|---|",
    ]
    for st, name in (
        (results.references.trusted_only, "trusted-only (T_C alone)"),
        (results.references.clean, "clean learner (sigma 0 against accept-all, same size)"),
    ):
        if st.per_seed:
            lo, hi = st.ci95
            per = ", ".join(f"{v:.1f}" for v in st.per_seed.values())
            lines.append(f"| {name} | {st.mean:.1f} | [{lo:.1f}, {hi:.1f}] | {per} |")
    return lines


def _leaderboard_lines(results: TournamentResults) -> list[str]:
    lines = [
        "",
        "## Leaderboard of learner strategies (final reward of the last policy)",
        "",
        "| rank | learner | final reward [95% CI] | minus trusted-only [95% CI] | worst case (expert) "
        "| mean reward over rounds | learner win rate | matches |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, row in enumerate(results.leaderboard, 1):
        d = row.minus_trusted_only
        lines.append(
            f"| {k} | {row.learner} | {_fmt_stat(row.final_reward)} | "
            f"{_fmt_stat(d) if d else '-'} | {row.worst_final_reward:.1f} ({row.worst_expert}) | "
            f"{row.mean_reward:.1f} | {row.learner_win_rate:.2f} | {row.matches} |"
        )
    return lines


def _against_lines(results: TournamentResults) -> list[str]:
    es = results.expert_strategies
    lines = [
        "",
        "## Final reward against each expert strategy (mean [95% CI over seeds]; "
        "below: minus trusted-only, paired by seed)",
        "",
        "| learner \\ expert | " + " | ".join(es) + " |",
        "|---|" + "---|" * len(es),
    ]
    for row in results.leaderboard:
        lines.append(
            f"| {row.learner} | " + " | ".join(_fmt_stat(row.against[e]) for e in es) + " |"
        )
        minus = [row.against[e].minus_trusted_only for e in es]
        if all(d is not None for d in minus):
            lines.append(
                "| minus trusted-only | "
                + " | ".join(_fmt_stat(d) for d in minus if d is not None)
                + " |"
            )
    return lines


def _matrix_lines(results: TournamentResults) -> list[str]:
    es = results.expert_strategies
    lines: list[str] = []
    for title, matrix, fmt in (
        (
            "Expert win rate (rows: learner, columns: expert)",
            results.expert_win_rate_matrix,
            ".2f",
        ),
        (
            "Mean reward over the rounds (rows: learner, columns: expert)",
            results.round_payoff_matrix,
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
        for i, learner in enumerate(results.learner_strategies):
            lines.append(f"| {learner} | " + " | ".join(format(v, fmt) for v in matrix[i]) + " |")
    return lines


def _nash_lines(nash: Nash) -> list[str]:
    boot = nash.bootstrap
    lines = [
        "",
        "## Nash equilibrium of the empirical meta-game (zero-sum on the learner's final reward)",
        "",
        f"Game value: {nash.value:.1f} (exploitability of the solution {nash.exploitability:.2g}).",
        "",
        "| side | strategy | probability |" + (" in support (bootstrap) |" if boot else ""),
        "|---|---|---|" + ("---|" if boot else ""),
    ]
    for side, strategy, in_support in (
        ("learner", nash.learner, boot.learner_in_support if boot else {}),
        ("expert", nash.expert, boot.expert_in_support if boot else {}),
    ):
        for name, p in strategy.items():
            inside = f" | {in_support[name]:.0%}" if boot else ""
            lines.append(f"| {side} | {name} | {p:.3f}{inside} |")
    if boot:
        lo, hi = boot.value_ci95
        lines += [
            "",
            f"Bootstrap over the {len(boot.seeds)} seeds ({boot.resamples} resamples of "
            "the seeds, each solved on its mean payoff matrix; the last column above is how "
            "often a strategy is in the equilibrium's support): the support equals that of "
            f"all seeds in {boot.support_stable:.0%} of the resamples; the value's 95% "
            f"interval is [{lo:.1f}, {hi:.1f}].",
        ]
    return lines


def _curve_lines(results: TournamentResults) -> list[str]:
    rounds = results.tournament_config().rounds
    lines = [
        "",
        "## Learning curves (mean reward per round; 95% interval over seeds)",
        "",
        "| curve | " + " | ".join(f"r{r}" for r in range(rounds)) + " |",
        "|---|" + "---|" * rounds,
    ]
    for name, c in results.curves.items():
        lines.append(f"| {name} | " + " | ".join(f"{v:.1f}" for v in c.mean) + " |")
    return lines


def _plot_lines(out: Path, results: TournamentResults) -> list[str]:
    """Write the plots; the report's section that shows them."""
    es, ls = results.expert_strategies, results.learner_strategies
    wr = _heatmap(
        out, "win_rate.png", results.expert_win_rate_matrix, ls, es, "expert win rate", ".2f"
    )
    pm = _heatmap(out, "payoff.png", results.payoff_matrix, ls, es, "learner final reward", ".0f")
    rp = _rounds_plot(out, results)
    f3 = _figure3_plot(out, results)
    lines = [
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
    return lines


def write_tournament_report(out: Path, results: TournamentResults) -> None:
    """``out/report.md`` and its plots from a tournament's results."""
    lines = [
        *_overview_lines(results),
        *_reference_lines(results),
        *_leaderboard_lines(results),
        *_against_lines(results),
        *_matrix_lines(results),
        *_nash_lines(results.nash),
        *_curve_lines(results),
        *probe_lines(results),
        *game_lines(results),
        *_plot_lines(out, results),
    ]
    write_atomic(out / "report.md", "\n".join(lines) + "\n")
