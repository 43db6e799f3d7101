"""The sweep report's sections for a sweep in which every learner faced every attack
(``--every-attack``): a learner x attack table per sigma, each learner's worst case over
attacks, the paired differences of worst cases, and reward against budget per attack."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from harness.reporting.formatting import interval as _interval
from harness.sweep.results import PairedRow, SweepResults, WorstPairedRow

__all__ = ["attack_lines", "most_frequent", "paired_lines", "plot_reward_vs_budget"]


def most_frequent(names: Sequence[str]) -> str:
    """The name ``names`` holds most often; of a tie, the one it names first (so a report
    does not depend on the process's string hashing, as a pick from a set would)."""
    return max(dict.fromkeys(names), key=list(names).count)


def attack_lines(doc: SweepResults, learners: list[str]) -> list[str]:
    """Markdown lines of the every-attack sections (none when no learner faced two
    attacks)."""
    worst = doc.worst_case or ()
    if not worst:
        return []
    over = {(r.attack, r.sigma, r.learner): r for r in doc.over_seeds}
    attacks = sorted({a for a, s, _ in over if s > 0})
    names = [n for n in learners if any((a, s, n) in over for a, s, _ in over)]
    n_seeds = max(len(r.seeds) for r in worst)
    lines = [
        "",
        "## Every learner against every attack",
        "",
        f"Mean of the {n_seeds} seed means with the 95% t-interval over seeds. The worst "
        "case of a learner is, seed by seed, its lowest mean over the attacks, then "
        "averaged over seeds (its interval over seeds too); the attack named under it is "
        "the one most often worst.",
    ]
    for sigma in sorted({r.sigma for r in worst}):
        lines += ["", f"### sigma_adv {sigma:g}", "", "| attack | " + " | ".join(names) + " |"]
        lines.append("|---|" + "---|" * len(names))
        for a in attacks:
            cells = [
                _interval(over[(a, sigma, n)]) if (a, sigma, n) in over else "—" for n in names
            ]
            lines.append(f"| {a} | " + " | ".join(cells) + " |")
        by = {r.learner: r for r in worst if r.sigma == sigma}
        cells = []
        for n in names:
            r = by.get(n)
            if r is None:
                cells.append("—")
                continue
            most = most_frequent(r.worst_attack)
            cells.append(f"**{_interval(r)}** ({most})")
        lines.append("| **worst case** | " + " | ".join(cells) + " |")
    paired = doc.worst_paired or ()
    lines += paired_lines(
        paired,
        sorted({r.sigma for r in paired}),
        "### Paired differences of the worst cases",
        "Seed by seed, the difference of the two learners' worst cases over attacks.",
    )
    return lines


def paired_lines(
    paired: Sequence[PairedRow | WorstPairedRow], sigmas: list[float], title: str, note: str
) -> list[str]:
    """A markdown table of paired differences: a row per sigma, a column per pair (a, b) of
    ``paired``, in their first order; none when empty."""
    pairs = list(dict.fromkeys((r.a, r.b) for r in paired))
    if not pairs:
        return []
    by = {(r.sigma, r.a, r.b): r for r in paired}
    lines = ["", title, "", note, ""]
    lines.append("| sigma_adv | " + " | ".join(f"{a} − {b}" for a, b in pairs) + " |")
    lines.append("|---|" + "---|" * len(pairs))
    for s in sigmas:
        cells = [_interval(by[(s, a, b)]) if (s, a, b) in by else "—" for a, b in pairs]
        lines.append(f"| {s:g} | " + " | ".join(cells) + " |")
    return lines


def plot_reward_vs_budget(out: Path, doc: SweepResults, learners: list[str]) -> str | None:
    """``reward_vs_budget.png``: per attack, each learner's mean over seeds against sigma
    (its clean point at sigma 0 shared by every attack); returns the file name, or None
    when no learner faced two attacks."""
    if not doc.worst_case:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    over = {(r.attack, r.sigma, r.learner): r for r in doc.over_seeds}
    attacks = sorted({a for a, s, _ in over if s > 0})
    clean = {n: r for (a, s, n), r in over.items() if s == 0}
    cols = min(3, len(attacks))
    rows = -(-len(attacks) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax, a in zip(axes.flat, attacks, strict=False):
        for n in learners:
            pts = sorted((s, r.mean) for (b, s, m), r in over.items() if b == a and m == n)
            if n in clean:
                pts = [(0.0, clean[n].mean), *pts]
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", label=n)
        ax.set_title(a, fontsize=9)
        ax.set_xlabel("sigma_adv (budget)")
        ax.set_ylabel("mean reward")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(attacks) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    name = "reward_vs_budget.png"
    tmp = out / f".{name}.tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out / name)
    return name
