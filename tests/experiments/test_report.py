"""The report's data and rendering: numbers (None where a level is never reached) in the
data, formatted only in the Markdown; the HTML page from the Markdown."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.experiments import ExperimentSpec, Variant
from ba2c.experiments.claims import ClaimRow, finals
from ba2c.experiments.report import (
    LabelResult,
    _render_row,
    claims_table,
    collect,
    digits_for,
    environment_summary,
    finished_of_planned,
    improvements,
    markdown_to_html,
    summary_rows,
    sweep_defaults,
)

ENV = "Pendulum-v1"


def _label(name: str, finals: list[float]) -> LabelResult:
    entry = LabelResult(name, "ba2c", {}, "#000000")
    entry.curves[ENV] = np.stack([np.linspace(-7.0, final, 30_000) for final in finals])
    return entry


def test_summary_rows_hold_numbers_and_none():
    labels = [_label("fast", [-2.0, -2.5, -3.5]), _label("slow", [-5.0, -5.5, -6.0])]
    rows = summary_rows(labels, ENV, (-4.0, -3.0), [25_000, 50_000])
    fast, slow = rows
    assert fast.seeds == 3 and slow.steps_to_levels == [None, None]
    assert isinstance(fast.steps_to_levels[0], int) and fast.steps_to_levels[0] < 30_000
    assert fast.values_at[1] is None  # the runs are shorter than 50k
    # the final value: each run's mean over the last tenth of its curve, as in the claims
    assert fast.final == pytest.approx(np.median(finals(labels[0].curves[ENV])))
    assert fast.final == pytest.approx(-2.5 - 0.05 * 4.5, abs=1e-3)  # the tenth's midpoint
    assert fast.iqm_ci[0] <= fast.iqm_final <= fast.iqm_ci[1]
    line = _render_row(slow)
    assert line.startswith("| slow | 3 | never | never | ") and "| n/a |" in line
    found = improvements(labels, ENV)
    assert [(f.reference, f.other, f.probability) for f in found] == [("fast", "slow", 1.0)]


def test_html_from_markdown():
    page = markdown_to_html(
        "# T\n\n**bold** `x` ![f](figures/a.png)\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n- item\n"
    )
    assert page.startswith("<!DOCTYPE html>") and "<h1>T</h1>" in page
    assert "<strong>bold</strong>" in page and "<code>x</code>" in page
    assert 'src="figures/a.png"' in page and page.count("<td>") == 2
    assert "<li>item</li>" in page


def test_collect_counts_the_runs_an_experiment_plans_and_those_finished(tmp_path):
    spec = ExperimentSpec(
        "plans", "Plans", (Variant("A", "ba2c", {}), Variant("B", "sb3", {})), seeds=3
    )
    labels = collect(spec, tmp_path / "no-results")
    assert [entry.planned for entry in labels] == [{ENV: 3}, {ENV: 3}]
    assert finished_of_planned(labels) == "0/6"
    labels[0].runs[ENV] = ["a run", "another"]  # as collect files finished runs
    assert finished_of_planned(labels) == "2/6"


def test_the_default_of_a_sweep_is_marked_and_the_reference_of_its_comparisons():
    sweep = ExperimentSpec(
        "betas",
        "betas",
        tuple(Variant(f"beta {b}", "ba2c", {"beta_actor": b}) for b in (0.03, 0.05, 0.07)),
    )
    assert sweep_defaults(sweep) == {"beta 0.05"}
    # networks alone are no sweep; a setting shared by every variant is not swept
    combos = ExperimentSpec(
        "c", "c", (Variant("FG", "ba2c", {}), Variant("T", "ba2c", {"actor": "torch"}))
    )
    assert sweep_defaults(combos) == set()
    floors = ExperimentSpec(
        "d",
        "d",
        tuple(Variant(f"d {d}", "ba2c", {"lr_decay": d, "lr_floor": 0.0}) for d in (0.99, 0.999)),
    )
    assert sweep_defaults(floors) == {"d 0.999"}
    labels = collect(sweep, None, data=__import__("pathlib").Path("/nonexistent-data"))
    assert [e.default for e in labels] == [False, True, False]
    assert len({e.colour for e in labels}) == 3  # a colour per label
    for entry, last in zip(labels, (-3.0, -2.0, -1.0), strict=True):
        entry.curves[ENV] = np.stack([np.linspace(-7.0, last + s, 3000) for s in (0, 0.1, 0.2)])
    found = improvements(labels, ENV)
    # against the figure's default, not the first label
    assert [(f.reference, f.other) for f in found] == [
        ("beta 0.05", "beta 0.03"),
        ("beta 0.05", "beta 0.07"),
    ]
    assert [f.probability for f in found] == [1.0, 0.0]


def test_mountaincar_tables_show_the_thousandths():
    assert digits_for([-0.0046, -0.0004, None]) == 4
    assert digits_for([-1.84, -0.004]) == 2
    assert digits_for([]) == 2


def test_the_summary_sets_ba2c_against_the_best_library_early_and_late():
    ba2c = _label("BA2C (FG actor, FG critic)", [-2.0, -2.1, -2.2])
    sb3 = LabelResult("SB3 PPO", "sb3", {}, "#000000")
    sb3.curves[ENV] = np.stack([np.linspace(-7.0, f, 30_000) ** 1 for f in (-1.0, -1.1, -1.2)])
    dop = LabelResult("Dopamine PPO", "dopamine", {}, "#000000")
    dop.curves[ENV] = np.full((3, 30_000), -6.0)
    lines = environment_summary({"fig1d": [ba2c, sb3, dop]})
    assert lines[0].startswith("| environment | from | BA2C early |")
    row = lines[2].split(" | ")
    assert row[0] == "| Pendulum-v1" and row[1] == "[fig1d](#figure-fig1d)"
    # early: BA2C's curves and SB3's are at the same place of their ramps (P = 0 there,
    # BA2C below); late, SB3 is best and above BA2C
    assert row[3].startswith("SB3 PPO ") and row[6].startswith("SB3 PPO ")
    assert row[4] == "0.00" and row[7].strip(" |") == "0.00"
    assert environment_summary({"fig1a": [ba2c]}) == []  # no library: no summary


def test_a_preset_grids_summary_sets_the_preset_against_the_libraries():
    def flat(label: str, algorithm: str, levels: list[float], **overrides) -> LabelResult:
        entry = LabelResult(label, algorithm, overrides, "#000000")
        entry.curves[ENV] = np.repeat(np.array(levels)[:, None], 30_000, axis=1)
        return entry

    paper = flat("BA2C (FG actor, FG critic)", "ba2c", [-2.0, -2.1, -2.2])
    preset = flat("BA2C, preset annealed", "ba2c", [-0.5, -0.6, -0.7], preset="annealed")
    sb3 = flat("SB3 PPO", "sb3", [-1.0, -1.0, -1.0])
    row = environment_summary({"annealed": [paper, preset, sb3]})[2].split(" | ")
    # the preset, named, beats SB3 PPO late where the paper's BA2C would not
    assert row[5].startswith("BA2C, preset annealed -0.60 ")
    assert row[7].strip(" |") == "1.00"
    plain = environment_summary({"fig1d": [paper, sb3]})[2].split(" | ")
    assert plain[5].startswith("-2.10 ") and plain[7].strip(" |") == "0.00"


def test_the_claims_table_shows_the_probability_and_marks_provisional_rows():
    labels = [_label("BA2C (FG actor, FG critic)", [-2.0, -2.5, -3.0])]
    row = ClaimRow(
        "fig1d: x",
        "p",
        "m",
        "consistent",
        probability=0.93,
        provisional="R n=2 of 5",
        experiments=("fig1d",),
    )
    lines = claims_table({"fig1d": labels}, rows=[row])
    assert "| fig1d: x | p | m — provisional: R n=2 of 5 | 0.93 | consistent (provisional) |" in (
        "\n".join(lines)
    )
    assert any("1 of them provisional" in line for line in lines)
    html = markdown_to_html("\n".join(lines))
    assert '<td class="v-consistent provisional">consistent (provisional)</td>' in html
