"""The README's every-attack tables (harness.reproduce.tables_attacks) rendered from a hand-built
sweep.json: every cell is the number of its row, the worst case is the worst-case row,
the evasion share is accepted / modified demonstrations."""

from harness.reproduce.tables_attacks import every_attack_margins, every_attack_table


def _row(attack, sigma, learner, mean):
    return {"attack": attack, "sigma": sigma, "learner": learner, "mean": mean, "ci95": [0, 1]}


DOC = {
    "over_seeds": [
        _row("reward-gradient", 0.0, "robust", 230.0),
        _row("reward-gradient", 0.54, "robust", 220.0),
        _row("mimicry", 0.54, "robust", 205.0),
        _row("reward-gradient", 0.54, "no-defence", -100.0),
        _row("mimicry", 0.54, "no-defence", 210.0),
    ],
    "worst_case": [
        {"sigma": 0.54, "learner": "robust", "mean": 204.0, "ci95": [190, 210]},
        {"sigma": 0.54, "learner": "no-defence", "mean": -100.0, "ci95": [-150, -50]},
    ],
    "worst_paired": [
        {"sigma": 0.54, "a": "robust", "b": "no-defence", "mean": 304.0, "ci95": [250, 350]},
    ],
    "paired": [
        {
            "attack": "mimicry",
            "sigma": 0.54,
            "a": "robust",
            "b": "no-defence",
            "mean": -5.0,
            "ci95": [-9, -1],
        },
    ],
    "detection": [
        {
            "attack": "mimicry",
            "sigma": 0.54,
            "learner": "robust",
            "modified_demos": 40,
            "modified_demos_accepted": 30,
        },
    ],
}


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
        return {"seed": seed, "sigma": 0.54, "attack": attack, "learner": learner, "mean": mean}

    doc = {
        "points": [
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
        ],
        "worst_paired": [
            {"sigma": 0.54, "a": "guarded", "b": "robust", "mean": 5.0, "ci95": [-1, 11]},
        ],
    }
    text = "\n".join(guard_table(doc))
    assert "| robust: points below trusted-only | 1 of 3, at worst -50.0 |" in text
    assert "| guarded: points below trusted-only | 0 of 3 |" in text
    assert "| guarded fell back to T_C alone | 2 of 3 |" in text
    assert "| worst case over attacks: guarded − robust | +5.0 [-1.0, 11.0] |" in text
    assert "guarded − trusted-only" not in text  # no such pair in the run


def test_a_variant_of_another_run_is_a_column_of_the_same_table():
    from harness.reproduce.tables_attacks import with_variant

    other = {
        "over_seeds": [
            _row("reward-gradient", 0.54, "partition-rule", 111.0),
            _row("reward-gradient", 0.54, "trusted-only", 5.0),  # not the variant: left out
        ],
        "worst_case": [{"sigma": 0.54, "learner": "partition-rule", "mean": 99.0, "ci95": [1, 2]}],
    }
    lines = every_attack_table(with_variant(DOC, other, "partition-rule", "as-written"))
    assert lines[0] == (
        "| sigma_adv | attack | no defence | Algorithm 1 as written (T_C start) | "
        "robust (defended + transition check) |"
    )
    rows = {tuple(c.strip() for c in line.strip("|").split("|"))[:2]: line for line in lines}
    assert "| 111.0 [0.0, 1.0] |" in rows[("0.54", "reward-gradient")]
    assert "**99.0 [1.0, 2.0]**" in rows[("0.54", "**worst case over attacks**")]
    assert "5.0" not in rows[("0.54", "reward-gradient")]
