"""The README's every-attack tables (harness.reproduce.tables_attacks) rendered from a hand-built
sweep: every cell is the number of its row, the worst case is the worst-case row,
the evasion share is accepted / modified demonstrations."""

import pytest

from harness.reproduce.tables_attacks import every_attack_margins, every_attack_table
from harness.sweep.config import SweepSettings
from harness.sweep.results import (
    Detection,
    DetectionRow,
    OverSeedsRow,
    PairedRow,
    PointRow,
    SweepResults,
    WorstPairedRow,
    WorstRow,
)


def _row(attack, sigma, learner, mean):
    return OverSeedsRow(attack, sigma, learner, (1,), (mean,), mean, (0, 1), mean)


def _worst(sigma, learner, mean, ci95):
    return WorstRow(sigma, learner, (1,), (mean,), ("mimicry",), ("mimicry",), mean, ci95)


def _worst_paired(sigma, a, b, mean, ci95):
    return WorstPairedRow(sigma, a, b, (1,), (mean,), mean, ci95)


def _sweep(**tables):
    """A sweep holding ``tables`` (every other table empty)."""
    empty = dict.fromkeys(
        ("points", "detection", "over_seeds", "paired", "worst_case", "worst_paired"), ()
    )
    return SweepResults(
        config=SweepSettings(), wall_seconds=1.0, platform={}, **{**empty, **tables}
    )


def _detection(modified_demos, accepted):
    return Detection.of_counts(
        tp=1,
        fp=0,
        fn=0,
        tn=0,
        clean_of_modified=0,
        repaired=0,
        modified_demos=modified_demos,
        modified_demos_accepted=accepted,
    )


DOC = _sweep(
    over_seeds=(
        _row("reward-gradient", 0.0, "robust", 230.0),
        _row("reward-gradient", 0.54, "robust", 220.0),
        _row("mimicry", 0.54, "robust", 205.0),
        _row("reward-gradient", 0.54, "no-defence", -100.0),
        _row("mimicry", 0.54, "no-defence", 210.0),
    ),
    worst_case=(
        _worst(0.54, "robust", 204.0, (190, 210)),
        _worst(0.54, "no-defence", -100.0, (-150, -50)),
    ),
    worst_paired=(_worst_paired(0.54, "robust", "no-defence", 304.0, (250, 350)),),
    paired=(PairedRow("mimicry", 0.54, "robust", "no-defence", (1,), (-5.0,), -5.0, (-9, -1)),),
    detection=(DetectionRow("mimicry", 0.54, "robust", _detection(40, 30)),),
)


def test_the_table_has_a_row_per_attack_and_the_worst_case():
    lines = every_attack_table(DOC)
    assert lines[0] == "| sigma_adv | attack | no defence | robust (defended + transition check) |"
    rows = {tuple(c.strip() for c in line.strip("|").split("|"))[:2]: line for line in lines}
    assert "220.0 [0.0, 1.0]" in rows[("0.54", "reward-gradient")]
    assert "-100.0 [0.0, 1.0]" in rows[("0.54", "reward-gradient")]
    # the attacks that know the defence come after the others, named as such
    assert lines.index(rows[("0.54", "mimicry (knows the defence)")]) > lines.index(
        rows[("0.54", "reward-gradient")]
    )
    worst = rows[("0.54", "**worst case over attacks**")]
    assert "**-100.0 [-150.0, -50.0]**" in worst and "**204.0 [190.0, 210.0]**" in worst
    assert rows[("0", "(clean)")].endswith("| — | 230.0 [0.0, 1.0] |")


def test_the_margins_are_paired_and_the_evasion_is_a_share_of_demonstrations():
    lines = every_attack_margins(DOC)
    text = "\n".join(lines)
    assert "| worst case: robust − no-defence | +304.0 [250.0, 350.0] |" in text
    assert "worst case: robust − trusted-only" not in text  # no such pair in the run
    assert "| mimicry: robust − no defence | -5.0 [-9.0, -1.0] |" in text
    assert "| mimicry: modified demonstrations robust lets in | 75% of 40 |" in text
    assert "| adaptive-state: modified demonstrations robust lets in | — |" in text


def test_the_guard_table_counts_points_below_trusted_only_and_fallbacks():
    from harness.reproduce.tables_attacks import guard_table

    def point(seed, attack, learner, mean):
        return PointRow(0.54, learner, seed, attack, mean, 0, mean, mean, mean, (0, 0), 1, 0, 0, 0)

    doc = _sweep(
        points=(
            # seed 1: robust below T_C under mimicry, the guard fell back to T_C
            point(1, "mimicry", "trusted-only", 200.0),
            point(1, "mimicry", "robust", 150.0),
            point(1, "mimicry", "guarded", 200.0),
            # seed 1, state noise: robust kept, above T_C
            point(1, "state-noise", "trusted-only", 200.0),
            point(1, "state-noise", "robust", 230.0),
            point(1, "state-noise", "guarded", 230.0),
            # seed 2: the guard fell back where robust was better (a cost)
            point(2, "mimicry", "trusted-only", 180.0),
            point(2, "mimicry", "robust", 220.0),
            point(2, "mimicry", "guarded", 180.0),
        ),
        worst_paired=(_worst_paired(0.54, "guarded", "robust", 5.0, (-1, 11)),),
    )
    text = "\n".join(guard_table(doc))
    assert "| robust: points below trusted-only | 1 of 3, at worst -50.0 |" in text
    assert "| guarded: points below trusted-only | 0 of 3 |" in text
    assert "| guarded fell back to T_C alone | 2 of 3 |" in text
    assert "| worst case over attacks: guarded − robust | +5.0 [-1.0, 11.0] |" in text
    assert "guarded − trusted-only" not in text  # no such pair in the run


def test_a_variant_of_another_run_is_a_column_of_the_same_table():
    from harness.reproduce.tables_attacks import with_variant

    other = _sweep(
        over_seeds=(
            _row("reward-gradient", 0.54, "partition-rule", 111.0),
            _row("reward-gradient", 0.54, "trusted-only", 5.0),  # not the variant: left out
        ),
        worst_case=(_worst(0.54, "partition-rule", 99.0, (1, 2)),),
    )
    lines = every_attack_table(with_variant(DOC, other, "partition-rule", "as-written"))
    assert lines[0] == (
        "| sigma_adv | attack | no defence | Algorithm 1 as written (T_C start) | "
        "robust (defended + transition check) |"
    )
    rows = {tuple(c.strip() for c in line.strip("|").split("|"))[:2]: line for line in lines}
    assert "| 111.0 [0.0, 1.0] |" in rows[("0.54", "reward-gradient")]
    assert "**99.0 [1.0, 2.0]**" in rows[("0.54", "**worst case over attacks**")]
    assert "5.0" not in rows[("0.54", "reward-gradient")]


def test_the_tables_read_a_sweep_json_document_as_its_records():
    """The tables take sweep.json's document (as the README's registry passes it) or its
    records; a document without its schema version is refused in one line."""
    doc = DOC.to_json()
    assert every_attack_table(doc) == every_attack_table(DOC)
    assert every_attack_margins(doc) == every_attack_margins(DOC)
    del doc["schema_version"]
    with pytest.raises(ValueError, match="no schema_version"):
        every_attack_table(doc)


def test_the_worst_attack_named_of_a_tie_is_the_first_in_seed_order():
    """At sigma 0 every attack ties (nothing is modified): the report names the first."""
    from harness.reporting.attacks import most_frequent

    assert most_frequent(["state-noise", "action-noise", "reward-gradient"]) == "state-noise"
    assert most_frequent(["b", "a", "a", "b", "c"]) == "b"
    assert most_frequent(["b", "a", "a"]) == "a"
